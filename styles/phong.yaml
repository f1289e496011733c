description: Phong shading with edge lines, Figure 5 (Equation 1 with k_d = 0.5, k_a = 0.1, white highlights)
shading:
  model: phong
  color: [0.5, 0.5, 0.5]
  ambient: 0.1
highlight:
  enabled: true
lines:
  enabled: true
