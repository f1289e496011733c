description: Metal shading with a cool-to-warm shift, Figure 10d (Section 4.3 stripes as the tone of Equation 2)
# Each stripe's intensity I, scaled by the stripes' upper bound to t = I / high, is also
# the tone parameter of Equation 2: colour = (1 - warm) I + warm (t k_warm + (1 - t) k_cool);
# the light's stripe stays white.
shading:
  model: metal
  smooth: true
  b: 0.4
  y: 0.4
  alpha: 0.2
  beta: 0.6
metal:
  stripes: 20
  warm: 0.6
highlight:
  enabled: false
lines:
  enabled: true
