description: Metal shading with edge lines, Figure 10c (Section 4.3)
shading:
  model: metal
  smooth: true
metal:
  stripes: 20
highlight:
  enabled: false
lines:
  enabled: true
