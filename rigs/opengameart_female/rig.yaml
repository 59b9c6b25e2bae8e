# human_female.obj: skeleton embedded by `depthpuppet rig import` (no skeleton in the file);
# mesh and joints in dm (units), bone-heat weights. Licence: URLs.
name: opengameart_female
units: dm
up: +y
forward: +z
mesh: human_female.obj
joints:
  - {name: hips, parent: null, head: [0.00418, 9.25401, 0.19032], tail: [0.00000, 10.02121, 0.15087]}
  - {name: spine, parent: hips, head: [0.00000, 10.02121, 0.15087], tail: [0.00000, 11.79169, 0.28591]}
  - {name: chest, parent: spine, head: [0.00000, 11.79169, 0.28591], tail: [0.00000, 15.15558, 0.05940]}
  - {name: neck, parent: chest, head: [0.00000, 15.15558, 0.05940], tail: [0.00000, 15.49813, 0.05940]}
  - {name: head, parent: neck, head: [0.00000, 15.49813, 0.05940], tail: [0.00000, 17.12819, 0.05940]}
  - {name: clavicle.L, parent: chest, head: [0.20553, 14.86166, 0.22470], tail: [1.06970, 15.03294, -0.11785]}
  - {name: upperarm.L, parent: clavicle.L, head: [1.06970, 15.03294, -0.11785], tail: [2.06359, 12.29763, -0.44040]}
  - {name: lowerarm.L, parent: upperarm.L, head: [2.06359, 12.29763, -0.44040], tail: [2.88783, 10.18911, -0.33276]}
  - {name: hand.L, parent: lowerarm.L, head: [2.88783, 10.18911, -0.33276], tail: [3.30506, 9.30327, 0.22113]}
  - {name: upperleg.L, parent: hips, head: [0.89130, 9.25401, 0.19024], tail: [0.79571, 5.14440, 0.26392]}
  - {name: lowerleg.L, parent: upperleg.L, head: [0.79571, 5.14440, 0.26392], tail: [0.78034, 0.77146, 0.00768]}
  - {name: foot.L, parent: lowerleg.L, head: [0.78034, 0.77146, 0.00768], tail: [0.79616, 0.34328, 1.66572]}
  - {name: clavicle.R, parent: chest, head: [-0.20553, 14.86166, 0.22470], tail: [-1.05979, 15.03294, -0.11785]}
  - {name: upperarm.R, parent: clavicle.R, head: [-1.05979, 15.03294, -0.11785], tail: [-2.05311, 12.29801, -0.43905]}
  - {name: lowerarm.R, parent: upperarm.R, head: [-2.05311, 12.29801, -0.43905], tail: [-2.87848, 10.19036, -0.33209]}
  - {name: hand.R, parent: lowerarm.R, head: [-2.87848, 10.19036, -0.33209], tail: [-3.29620, 9.30501, 0.22181]}
  - {name: upperleg.R, parent: hips, head: [-0.88294, 9.25401, 0.19041], tail: [-0.78899, 5.14440, 0.26419]}
  - {name: lowerleg.R, parent: upperleg.R, head: [-0.78899, 5.14440, 0.26419], tail: [-0.77573, 0.77146, 0.00786]}
  - {name: foot.R, parent: lowerleg.R, head: [-0.77573, 0.77146, 0.00786], tail: [-0.79177, 0.34328, 1.66589]}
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
  NECK: {joint: chest, position: [0.00496, 15.03294, -0.11785]}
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
