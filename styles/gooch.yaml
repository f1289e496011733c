description: Gooch tone shading, Figure 7 (Equations 2-3, warm toward the light) with highlights and edge lines
# b, y: strength of the cool-to-warm shift; alpha, beta: prominence of the object colour
# and the luminance shift (Section 4.2, Figure 7: b = 0.4, y = 0.4, alpha = 0.2, beta = 0.6).
shading:
  model: gooch
  smooth: true
  b: 0.4
  y: 0.4
  alpha: 0.2
  beta: 0.6
highlight:
  enabled: true
lines:
  enabled: true
