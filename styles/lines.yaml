description: Highlights and edge lines only, Figure 4 (no shading; a constant light grey under white highlights)
shading:
  model: constant
  color: [0.82, 0.82, 0.82]
highlight:
  enabled: true
  strength: 1.0
lines:
  enabled: true
