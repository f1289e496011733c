description: Gooch tone shading with Figure 8's parameters (b = 0.55, y = 0.3, alpha = 0.25, beta = 0.5)
shading:
  model: gooch
  b: 0.55
  y: 0.3
  alpha: 0.25
  beta: 0.5
