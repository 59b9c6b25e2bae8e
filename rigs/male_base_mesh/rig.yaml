# Imported from male_base_mesh.glb by `depthpuppet rig import` (56 bones -> 19 joints).
# Bone map (rig joint <- source bone; override with `rig import --bone JOINT=BONE`, or edit
# artist_bones below: a source bone's weights go to the rig joint that lists it):
#   hips         <- spine
#   spine        <- spine.001
#   chest        <- spine.002
#   neck         <- spine.004
#   head         <- spine.005
#   clavicle.L   <- shoulder.L
#   upperarm.L   <- upper_arm.L
#   lowerarm.L   <- forearm.L
#   hand.L       <- hand.L
#   upperleg.L   <- thigh.L
#   lowerleg.L   <- shin.L
#   foot.L       <- foot.L
#   clavicle.R   <- shoulder.R
#   upperarm.R   <- upper_arm.R
#   lowerarm.R   <- forearm.R
#   hand.R       <- hand.R
#   upperleg.R   <- thigh.R
#   lowerleg.R   <- shin.R
#   foot.R       <- foot.R
name: male_base_mesh
units: m
up: +y
forward: +z
mesh: mesh.obj
artist_weights: {file: male_base_mesh.glb, format: gltf}
artist_bones:     # rig joint: source bones whose artist weights it takes (they follow it)
  hips: [spine, pelvis.L, pelvis.R]
  spine: [spine.001]
  chest: [spine.002, spine.003]
  neck: [spine.004]
  head: [spine.005]
  clavicle.L: [shoulder.L]
  upperarm.L: [upper_arm.L]
  lowerarm.L: [forearm.L]
  hand.L: [hand.L, f_index.01.L, f_index.02.L, f_index.03.L, thumb.01.L, thumb.02.L, thumb.03.L, f_middle.01.L, f_middle.02.L, f_middle.03.L, f_ring.01.L, f_ring.02.L, f_ring.03.L, f_pinky.01.L, f_pinky.02.L, f_pinky.03.L]
  upperleg.L: [thigh.L]
  lowerleg.L: [shin.L]
  foot.L: [foot.L, toe.L, heel.02.L]
  clavicle.R: [shoulder.R]
  upperarm.R: [upper_arm.R]
  lowerarm.R: [forearm.R]
  hand.R: [hand.R, f_index.01.R, f_index.02.R, f_index.03.R, thumb.01.R, thumb.02.R, thumb.03.R, f_middle.01.R, f_middle.02.R, f_middle.03.R, f_ring.01.R, f_ring.02.R, f_ring.03.R, f_pinky.01.R, f_pinky.02.R, f_pinky.03.R]
  upperleg.R: [thigh.R]
  lowerleg.R: [shin.R]
  foot.R: [foot.R, toe.R, heel.02.R]
joints:
  - {name: hips, parent: null, head: [0.00000, -0.08010, 0.01480], tail: [0.00000, 0.06730, 0.03280]}
  - {name: spine, parent: hips, head: [0.00000, 0.06730, 0.03280], tail: [-0.00000, 0.29290, 0.03960]}
  - {name: chest, parent: spine, head: [-0.00000, 0.29290, 0.03960], tail: [0.00000, 0.64820, -0.01140]}
  - {name: neck, parent: chest, head: [0.00000, 0.64820, -0.01140], tail: [-0.00000, 0.70570, -0.00700]}
  - {name: head, parent: neck, head: [-0.00000, 0.70570, -0.00700], tail: [-0.00000, 0.94766, -0.00700]}
  - {name: clavicle.L, parent: chest, head: [0.01830, 0.60510, 0.08840], tail: [0.19530, 0.58460, -0.02670]}
  - {name: upperarm.L, parent: clavicle.L, head: [0.19530, 0.58460, -0.02670], tail: [0.37240, 0.30910, -0.00850]}
  - {name: lowerarm.L, parent: upperarm.L, head: [0.37240, 0.30910, -0.00850], tail: [0.50940, 0.11610, 0.03080]}
  - {name: hand.L, parent: lowerarm.L, head: [0.50940, 0.11610, 0.03080], tail: [0.55760, 0.03093, 0.04348]}
  - {name: upperleg.L, parent: hips, head: [0.09800, -0.01800, 0.01760], tail: [0.08800, -0.41280, -0.00140]}
  - {name: lowerleg.L, parent: upperleg.L, head: [0.08800, -0.41280, -0.00140], tail: [0.06800, -0.91480, -0.01620]}
  - {name: foot.L, parent: lowerleg.L, head: [0.06800, -0.91480, -0.01620], tail: [0.04900, -0.99165, 0.02375]}
  - {name: clavicle.R, parent: chest, head: [-0.01830, 0.60510, 0.08840], tail: [-0.19530, 0.58460, -0.02670]}
  - {name: upperarm.R, parent: clavicle.R, head: [-0.19530, 0.58460, -0.02670], tail: [-0.37240, 0.30910, -0.00850]}
  - {name: lowerarm.R, parent: upperarm.R, head: [-0.37240, 0.30910, -0.00850], tail: [-0.50940, 0.11610, 0.03080]}
  - {name: hand.R, parent: lowerarm.R, head: [-0.50940, 0.11610, 0.03080], tail: [-0.55760, 0.03093, 0.04348]}
  - {name: upperleg.R, parent: hips, head: [-0.09800, -0.01800, 0.01760], tail: [-0.08800, -0.41280, -0.00140]}
  - {name: lowerleg.R, parent: upperleg.R, head: [-0.08800, -0.41280, -0.00140], tail: [-0.06800, -0.91480, -0.01620]}
  - {name: foot.R, parent: lowerleg.R, head: [-0.06800, -0.91480, -0.01620], tail: [-0.04900, -0.99165, 0.02375]}
sensor: nite15
drive:            # rig joint: [from, to] sensor joints whose direction the bone follows
  hips: [R_HIP, L_HIP]
  spine: [PELVIS, TORSO]
  chest: [TORSO, NECK]
  neck: [NECK, HEAD]
  clavicle.L: [NECK, L_SHOULDER]
  upperarm.L: [L_SHOULDER, L_ELBOW]
  lowerarm.L: [L_ELBOW, L_HAND]
  clavicle.R: [NECK, R_SHOULDER]
  upperarm.R: [R_SHOULDER, R_ELBOW]
  lowerarm.R: [R_ELBOW, R_HAND]
  upperleg.L: [L_HIP, L_KNEE]
  lowerleg.L: [L_KNEE, L_FOOT]
  upperleg.R: [R_HIP, R_KNEE]
  lowerleg.R: [R_KNEE, R_FOOT]
landmarks:        # sensor joint: rig joint (its head), or {joint, at: fraction} / {joint, position}
  HEAD: {joint: head, at: 0.5}
  NECK: {joint: chest, position: [0.00000, 0.58460, -0.02670]}
  TORSO: chest
  L_SHOULDER: upperarm.L
  L_ELBOW: lowerarm.L
  L_HAND: hand.L
  L_HIP: upperleg.L
  L_KNEE: lowerleg.L
  L_FOOT: foot.L
  R_SHOULDER: upperarm.R
  R_ELBOW: lowerarm.R
  R_HAND: hand.R
  R_HIP: upperleg.R
  R_KNEE: lowerleg.R
  R_FOOT: foot.R
