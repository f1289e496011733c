description: Metal shading without edge lines, Figure 10b (Section 4.3 anisotropic stripes)
# Twenty stripes of random intensity in [0, 0.5] (seeded), the one nearest the light white,
# linearly interpolated between stripe centres, laid across the streak axis (estimated per
# part: the direction the normals are most nearly perpendicular to) so that the streaks
# run along the axis of minimum curvature.
shading:
  model: metal
  smooth: true
metal:
  stripes: 20
  low: 0.0
  high: 0.5
  warm: 0.0
highlight:
  enabled: false
lines:
  enabled: false
