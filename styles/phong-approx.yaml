description: Two-light Phong approximation of the tone model, Figure 11d (Section 4.4; no highlight)
# Lights at l and -l with intensities (k_warm - k_cool)/2 and (k_cool - k_warm)/2 over an
# ambient (k_cool + k_warm)/2 on a white object, clamped like a frame buffer; equal to the
# tone model wherever no channel clamps. The highlight is off, as in the paper.
shading:
  model: two-light
  smooth: true
  b: 0.4
  y: 0.4
  alpha: 0.2
  beta: 0.6
highlight:
  enabled: false
lines:
  enabled: true
