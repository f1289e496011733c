# The assembly of scene.yaml, exploded: `explode: auto` moves the parts apart along the
# assembly's main axis (here z), the plate (the largest part) staying, until their outlines
# are 5 mm apart on the page, and draws dashed trail lines back to where each part sits.
# `vecillus render samples/assembly/exploded.yaml -o exploded.svg`
description: Pulley assembly, exploded, with trail lines
parts:
  - name: plate
    mesh: plate.stl
    material: {type: matte, color: "#9fb4c8"}
  - name: bushing
    mesh: bushing.ply
    translate: [0, 0, 8]
    material: {type: matte, color: "#d9b26f"}
  - name: shaft
    mesh: shaft.ply
    translate: [0, 0, 8]
    material: {type: metal, axis: [0, 0, 1]}
  - name: pulley
    mesh: pulley.ply
    translate: [0, 0, 56]
    material: {type: matte, color: "#e0e0e0"}
  - {name: bolt-1, mesh: bolt.stl, translate: [40, 20, 8], rotate: [0, 0, 15], material: {type: metal}}
  - {name: bolt-2, mesh: bolt.stl, translate: [-40, 20, 8], rotate: [0, 0, 40], material: {type: metal}}
  - {name: bolt-3, mesh: bolt.stl, translate: [-40, -20, 8], rotate: [0, 0, 5], material: {type: metal}}
  - {name: bolt-4, mesh: bolt.stl, translate: [40, -20, 8], rotate: [0, 0, 25], material: {type: metal}}
camera: {view: iso}
light: {direction: [1, 1, 0]}
style: gooch
page: {size: 800x600, margin: 0.05}
explode: auto
