description: Gooch tone shading, Figure 7 (Equations 2-3, warm toward the light) with highlights and edge lines
shading:
  model: gooch
  b: 0.4
  y: 0.4
  alpha: 0.2
  beta: 0.6
highlight:
  enabled: true
lines:
  enabled: true
