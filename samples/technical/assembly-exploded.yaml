# The pulley assembly of samples/assembly/ exploded (explode: auto), with trail lines, item
# balloons and a parts list (labels: auto),
# in the flat style on a white page:
#   vecillus render samples/technical/assembly-exploded.yaml -o assembly-exploded.svg
description: Pulley assembly, exploded, with trail lines, balloons and a parts list
parts:
  - name: plate
    mesh: ../assembly/plate.stl
    material: {type: matte, color: "#9fb4c8"}
  - name: bushing
    mesh: ../assembly/bushing.ply
    translate: [0, 0, 8]
    material: {type: matte, color: "#d9b26f"}
  - name: shaft
    mesh: ../assembly/shaft.ply
    translate: [0, 0, 8]
    material: {type: metal, axis: [0, 0, 1]}
  - name: pulley
    mesh: ../assembly/pulley.ply
    translate: [0, 0, 56]
    material: {type: matte, color: "#e0e0e0"}
  - {name: bolt-1, mesh: ../assembly/bolt.stl, translate: [40, 20, 8], rotate: [0, 0, 15], material: {type: metal}}
  - {name: bolt-2, mesh: ../assembly/bolt.stl, translate: [-40, 20, 8], rotate: [0, 0, 40], material: {type: metal}}
  - {name: bolt-3, mesh: ../assembly/bolt.stl, translate: [-40, -20, 8], rotate: [0, 0, 5], material: {type: metal}}
  - {name: bolt-4, mesh: ../assembly/bolt.stl, translate: [40, -20, 8], rotate: [0, 0, 25], material: {type: metal}}
camera: {view: iso}
light: {direction: [1, 1, 0]}
style: {name: flat, set: {page.background: white, page.precision: 1}}
page: {size: 600x800, margin: 0.05}
labels: auto
explode: auto
