# test.obj: skeleton embedded by `depthpuppet rig import` (no skeleton in the file);
# mesh and joints in 0.429048 (units), bone-heat weights. Licence: see the source.
name: pinocchio
units: 0.429048
up: +y
forward: +z
mesh: test.obj
joints:
  - {name: hips, parent: null, head: [-0.01070, -0.61090, 0.00015], tail: [-0.01241, -0.43979, 0.00312]}
  - {name: spine, parent: hips, head: [-0.01241, -0.43979, 0.00312], tail: [-0.01241, -0.04493, -0.01753]}
  - {name: chest, parent: spine, head: [-0.01241, -0.04493, -0.01753], tail: [-0.01241, 0.70530, 0.00001]}
  - {name: neck, parent: chest, head: [-0.01241, 0.70530, 0.00001], tail: [-0.01241, 0.97042, 0.00001]}
  - {name: head, parent: neck, head: [-0.01241, 0.97042, 0.00001], tail: [-0.01241, 1.83028, 0.00001]}
  - {name: clavicle.L, parent: chest, head: [0.03653, 0.54215, 0.08054], tail: [0.44669, 0.58293, -0.00103]}
  - {name: upperarm.L, parent: clavicle.L, head: [0.44669, 0.58293, -0.00103], tail: [0.86200, 0.09267, 0.00041]}
  - {name: lowerarm.L, parent: upperarm.L, head: [0.86200, 0.09267, 0.00041], tail: [1.10140, -0.35525, 0.00515]}
  - {name: hand.L, parent: lowerarm.L, head: [1.10140, -0.35525, 0.00515], tail: [1.25181, -0.52189, 0.00184]}
  - {name: upperleg.L, parent: hips, head: [0.26080, -0.61090, 0.00050], tail: [0.35257, -1.36679, -0.00001]}
  - {name: lowerleg.L, parent: upperleg.L, head: [0.35257, -1.36679, -0.00001], tail: [0.37732, -2.06498, -0.00000]}
  - {name: foot.L, parent: lowerleg.L, head: [0.37732, -2.06498, -0.00000], tail: [0.40670, -2.16695, 0.14246]}
  - {name: clavicle.R, parent: chest, head: [-0.06136, 0.54215, 0.08054], tail: [-0.47152, 0.58293, -0.00103]}
  - {name: upperarm.R, parent: clavicle.R, head: [-0.47152, 0.58293, -0.00103], tail: [-0.93021, 0.07969, -0.00217]}
  - {name: lowerarm.R, parent: upperarm.R, head: [-0.93021, 0.07969, -0.00217], tail: [-1.23366, -0.36435, 0.00033]}
  - {name: hand.R, parent: lowerarm.R, head: [-1.23366, -0.36435, 0.00033], tail: [-1.42234, -0.51466, -0.00010]}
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
  NECK: {joint: chest, position: [-0.01241, 0.58293, -0.00103]}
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
