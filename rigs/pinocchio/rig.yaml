# test.obj: skeleton embedded by `depthpuppet rig import` (no skeleton in the file);
# mesh and joints in 0.429048 (units), bone-heat weights. Licence: see the source.
name: pinocchio
units: 0.429048
up: +y
forward: +z
mesh: test.obj
joints:
  - {name: hips, parent: null, head: [-0.01070, -0.61090, 0.00015], tail: [-0.01241, -0.41476, 0.00411]}
  - {name: spine, parent: hips, head: [-0.01241, -0.41476, 0.00411], tail: [-0.01241, 0.03785, -0.01216]}
  - {name: chest, parent: spine, head: [-0.01241, 0.03785, -0.01216], tail: [-0.01241, 0.89782, 0.00001]}
  - {name: neck, parent: chest, head: [-0.01241, 0.89782, 0.00001], tail: [-0.01241, 0.97940, 0.00001]}
  - {name: head, parent: neck, head: [-0.01241, 0.97940, 0.00001], tail: [-0.01241, 1.83028, 0.00001]}
  - {name: clavicle.L, parent: chest, head: [0.03653, 0.77401, 0.08152], tail: [0.30234, 0.81480, -0.00006]}
  - {name: upperarm.L, parent: clavicle.L, head: [0.30234, 0.81480, -0.00006], tail: [0.77399, 0.22255, 0.00078]}
  - {name: lowerarm.L, parent: upperarm.L, head: [0.77399, 0.22255, 0.00078], tail: [1.07690, -0.29024, 0.00387]}
  - {name: hand.L, parent: lowerarm.L, head: [1.07690, -0.29024, 0.00387], tail: [1.23763, -0.49912, 0.00193]}
  - {name: upperleg.L, parent: hips, head: [0.26080, -0.61090, 0.00050], tail: [0.35257, -1.36679, -0.00001]}
  - {name: lowerleg.L, parent: upperleg.L, head: [0.35257, -1.36679, -0.00001], tail: [0.37732, -2.06498, -0.00000]}
  - {name: foot.L, parent: lowerleg.L, head: [0.37732, -2.06498, -0.00000], tail: [0.40670, -2.16695, 0.14246]}
  - {name: clavicle.R, parent: chest, head: [-0.06136, 0.77401, 0.08152], tail: [-0.22894, 0.81480, -0.00006]}
  - {name: upperarm.R, parent: clavicle.R, head: [-0.22894, 0.81480, -0.00006], tail: [-0.77476, 0.20012, -0.01263]}
  - {name: lowerarm.R, parent: upperarm.R, head: [-0.77476, 0.20012, -0.01263], tail: [-1.20450, -0.28121, 0.00163]}
  - {name: hand.R, parent: lowerarm.R, head: [-1.20450, -0.28121, 0.00163], tail: [-1.39853, -0.49190, -0.00000]}
  - {name: upperleg.R, parent: hips, head: [-0.28221, -0.61090, -0.00019], tail: [-0.33355, -1.36679, 0.00213]}
  - {name: lowerleg.R, parent: upperleg.R, head: [-0.33355, -1.36679, 0.00213], tail: [-0.42775, -2.06498, -0.00208]}
  - {name: foot.R, parent: lowerleg.R, head: [-0.42775, -2.06498, -0.00208], tail: [-0.59922, -2.16695, 0.12325]}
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
  NECK: {joint: chest, position: [0.03670, 0.81480, -0.00006]}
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
