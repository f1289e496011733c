description: Technical drawing (ISO 128) - white faces, solid visible edges, dashed hidden edges
# No shading and no highlights: every face is white (a constant k_d of 1), so the drawing is
# its lines. Visible edges are continuous wide lines, all of one width, and hidden edges
# dashed narrow lines of half that width (ISO 128 line type 02: dashes of 12 line widths,
# gaps of 3), drawn under the visible ones.
shading:
  model: constant
  smooth: false
  color: [1.0, 1.0, 1.0]
highlight:
  enabled: false
lines:
  enabled: true
  silhouette_width: 1.4
  boundary_width: 1.4
  crease_width: 1.4
  material_width: 1.4
  intersection_width: 1.4
  hidden: dashed
  hidden_width: 0.7
  hidden_dash: [8.4, 2.1]
