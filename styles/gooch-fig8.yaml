description: Gooch tone shading with Figure 8's parameters (b = 0.55, y = 0.3, alpha = 0.25, beta = 0.5)
# Equations 2-3 as in Figure 7; only the four free parameters change (Section 4.2).
shading:
  model: gooch
  smooth: true
  b: 0.55
  y: 0.3
  alpha: 0.25
  beta: 0.5
