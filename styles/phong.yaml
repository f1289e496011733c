description: Phong shading with edge lines, Figure 5 (Equation 1 with k_d = 0.5, k_a = 0.1, white highlights)
# I = k_d k_a + k_d max(0, l.n) plus the Phong highlight; the light is the same one the
# tone styles use (up and to the right, perpendicular to the gaze), so the dark half hides
# detail and edge lines, which is the point Figure 5 makes.
shading:
  model: phong
  smooth: true
  color: [0.5, 0.5, 0.5]
  ambient: 0.1
highlight:
  enabled: true
lines:
  enabled: true
