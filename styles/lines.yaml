description: Highlights and edge lines only, Figure 4 (no shading; a constant light grey under white highlights)
# No orientation-dependent shading at all: a constant k_d with crisp white highlight
# shapes where the Phong term passes the threshold, and black edge lines.
shading:
  model: constant
  smooth: true
  color: [0.7, 0.7, 0.7]
highlight:
  enabled: true
  mode: shape
  strength: 1.0
  threshold: 0.35
lines:
  enabled: true
