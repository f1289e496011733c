# Documentation figures of the assembly: `vecillus build samples/assembly/figures.yaml`
# (incremental: unchanged figures are skipped; -j N for N worker processes).
output_dir: figures
figures:
  - name: assembly-iso
    scene: scene.yaml
    outputs: [assembly-iso.svg, assembly-iso.png, assembly-iso.pdf]
  - name: assembly-front
    scene: scene.yaml
    view: front
    style: gooch-fig8
    size: 800x500
    outputs: [assembly-front.svg, assembly-front.png, assembly-front.pdf]
  - name: pulley-dimetric
    mesh: pulley.ply
    view: dimetric
    set: {shading.color: "#e0e0e0"}
    size: 600x450
    scale: 2
    outputs: [pulley-dimetric.svg, pulley-dimetric.png, pulley-dimetric.pdf]
