# human_male.obj: skeleton embedded by `depthpuppet rig import` (no skeleton in the file);
# mesh and joints in dm (units), bone-heat weights. Licence: URLs.
name: opengameart_male
units: dm
up: +y
forward: +z
mesh: human_male.obj
joints:
  - {name: hips, parent: null, head: [-0.00480, 9.48993, 0.30486], tail: [0.00000, 10.16792, 0.23385]}
  - {name: spine, parent: hips, head: [0.00000, 10.16792, 0.23385], tail: [0.00000, 11.73251, 0.12764]}
  - {name: chest, parent: spine, head: [0.00000, 11.73251, 0.12764], tail: [0.00000, 14.70522, 0.00926]}
  - {name: neck, parent: chest, head: [0.00000, 14.70522, 0.00926], tail: [0.00000, 15.71366, 0.00926]}
  - {name: head, parent: neck, head: [0.00000, 15.71366, 0.00926], tail: [0.00000, 17.34339, 0.00926]}
  - {name: clavicle.L, parent: chest, head: [0.20811, 14.01152, -0.01880], tail: [1.43853, 14.18494, -0.36565]}
  - {name: upperarm.L, parent: clavicle.L, head: [1.43853, 14.18494, -0.36565], tail: [2.58855, 11.84973, -0.37699]}
  - {name: lowerarm.L, parent: upperarm.L, head: [2.58855, 11.84973, -0.37699], tail: [3.10125, 10.00546, 0.17128]}
  - {name: hand.L, parent: lowerarm.L, head: [3.10125, 10.00546, 0.17128], tail: [3.34598, 9.30940, 0.87104]}
  - {name: upperleg.L, parent: hips, head: [0.83608, 9.48993, 0.30681], tail: [0.79091, 5.28158, 0.34791]}
  - {name: lowerleg.L, parent: upperleg.L, head: [0.79091, 5.28158, 0.34791], tail: [0.71408, 0.78115, 0.01240]}
  - {name: foot.L, parent: lowerleg.L, head: [0.71408, 0.78115, 0.01240], tail: [0.76310, 0.34758, 1.67675]}
  - {name: clavicle.R, parent: chest, head: [-0.20811, 14.01152, -0.01880], tail: [-1.42360, 14.18494, -0.36565]}
  - {name: upperarm.R, parent: clavicle.R, head: [-1.42360, 14.18494, -0.36565], tail: [-2.58203, 11.85672, -0.38799]}
  - {name: lowerarm.R, parent: upperarm.R, head: [-2.58203, 11.85672, -0.38799], tail: [-3.10328, 10.01653, 0.15727]}
  - {name: hand.R, parent: lowerarm.R, head: [-3.10328, 10.01653, 0.15727], tail: [-3.35399, 9.32222, 0.85601]}
  - {name: upperleg.R, parent: hips, head: [-0.84568, 9.48993, 0.30290], tail: [-0.80858, 5.28158, 0.33766]}
  - {name: lowerleg.R, parent: upperleg.R, head: [-0.80858, 5.28158, 0.33766], tail: [-0.74858, 0.78115, 0.00529]}
  - {name: foot.R, parent: lowerleg.R, head: [-0.74858, 0.78115, 0.00529], tail: [-0.81134, 0.34758, 1.67306]}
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
  NECK: {joint: chest, position: [0.00746, 14.18494, -0.36565]}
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
