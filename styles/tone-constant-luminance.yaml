description: Approximately constant-luminance cool-to-warm tone, Figure 6 (Equation 2, little luminance change)
# Equations 2-3 with the parameters chosen so that k_cool and k_warm have equal luminance
# (Rec. 709 weights) for the default grey k_d = 0.75: Y(k_cool) = 0.75 alpha + 0.0722 b,
# Y(k_warm) = 0.75 beta + 0.9278 y; b = 0.55, y = 0.15, alpha = 0.45, beta = 0.317 give
# Y = 0.377 for both. The hue shift alone carries the shape, subtly, as the paper says.
shading:
  model: gooch
  smooth: true
  b: 0.55
  y: 0.15
  alpha: 0.45
  beta: 0.317
highlight:
  enabled: true
lines:
  enabled: true
