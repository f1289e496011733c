description: Flat colours for hand editing - one colour per part, no gradients, no highlights, no seam strokes, edge lines
# Every face of a part is painted its own colour (the constant model: k_d, or a scene
# part's material colour), unshaded and flat, so the fills of a part merge into a few
# paths of one colour that an editor recolours with one click; the edge lines carry the
# form; metal parts get four light stripes. No highlights, and no seam strokes (page.seam_width 0): fills meet without the
# own-colour stroke that closes anti-aliasing seams, so each path is just its outline.
shading:
  model: constant
  smooth: false
  color: [0.85, 0.85, 0.85]
highlight:
  enabled: false
# metal parts keep the metal model's stripes (a scene part's material): few and light,
# so a metal part is a handful of grey paths that its black edge lines stay clear of
metal:
  stripes: 4
  low: 0.55
  high: 0.8
lines:
  enabled: true
page:
  seam_width: 0
