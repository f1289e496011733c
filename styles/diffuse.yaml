description: Diffuse shading, Figure 3 (Equation 1 with k_d = 1, k_a = 0; no highlights, no lines)
# I = k_d k_a + k_d max(0, l.n) with k_d = 1, k_a = 0: everything facing away from the light
# is black, which is why Figure 3 hides shape in its dark regions.
shading:
  model: phong
  smooth: true
  color: [1.0, 1.0, 1.0]
  ambient: 0.0
highlight:
  enabled: false
lines:
  enabled: false
