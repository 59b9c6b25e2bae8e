# Imported from Witch.gltf by `depthpuppet rig import` (62 bones -> 19 joints).
# Bone map (rig joint <- source bone; override with `rig import --bone JOINT=BONE`, or edit
# artist_bones below: a source bone's weights go to the rig joint that lists it):
#   hips         <- Hips
#   spine        <- Abdomen
#   chest        <- Torso
#   neck         <- Neck
#   head         <- Head
#   clavicle.L   <- Shoulder.L
#   upperarm.L   <- UpperArm.L
#   lowerarm.L   <- LowerArm.L
#   hand.L       <- Wrist.L
#   upperleg.L   <- UpperLeg.L
#   lowerleg.L   <- LowerLeg.L
#   foot.L       <- Foot.L
#   clavicle.R   <- Shoulder.R
#   upperarm.R   <- UpperArm.R
#   lowerarm.R   <- LowerArm.R
#   hand.R       <- Wrist.R
#   upperleg.R   <- UpperLeg.R
#   lowerleg.R   <- LowerLeg.R
#   foot.R       <- Foot.R
name: witch
units: m
up: +y
forward: +z
mesh: mesh.obj
artist_weights: {file: Witch.gltf, format: gltf}
artist_bones:     # rig joint: source bones whose artist weights it takes (they follow it)
  hips: [Root, Body, Hips, PT.L, PT.R]
  spine: [Abdomen]
  chest: [Torso, Chest]
  neck: [Neck]
  head: [Head]
  clavicle.L: [Shoulder.L]
  upperarm.L: [UpperArm.L]
  lowerarm.L: [LowerArm.L]
  hand.L: [Wrist.L, Index1.L, Index2.L, Index3.L, Index4.L, Middle1.L, Middle2.L, Middle3.L, Middle4.L, Ring1.L, Ring2.L, Ring3.L, Ring4.L, Pinky1.L, Pinky2.L, Pinky3.L, Pinky4.L, Thumb1.L, Thumb2.L, Thumb3.L]
  upperleg.L: [UpperLeg.L]
  lowerleg.L: [LowerLeg.L]
  foot.L: [Foot.L]
  clavicle.R: [Shoulder.R]
  upperarm.R: [UpperArm.R]
  lowerarm.R: [LowerArm.R]
  hand.R: [Wrist.R, Index1.R, Index2.R, Index3.R, Index4.R, Middle1.R, Middle2.R, Middle3.R, Middle4.R, Ring1.R, Ring2.R, Ring3.R, Ring4.R, Pinky1.R, Pinky2.R, Pinky3.R, Pinky4.R, Thumb1.R, Thumb2.R, Thumb3.R]
  upperleg.R: [UpperLeg.R]
  lowerleg.R: [LowerLeg.R]
  foot.R: [Foot.R]
joints:
  - {name: hips, parent: null, head: [-0.00034, 1.00229, 0.07779], tail: [-0.00034, 1.10737, 0.06309]}
  - {name: spine, parent: hips, head: [-0.00034, 1.10737, 0.06309], tail: [-0.00034, 1.24693, 0.03804]}
  - {name: chest, parent: spine, head: [-0.00034, 1.24693, 0.03804], tail: [-0.00034, 1.51053, 0.04308]}
  - {name: neck, parent: chest, head: [-0.00034, 1.51053, 0.04308], tail: [-0.00034, 1.58726, 0.04308]}
  - {name: head, parent: neck, head: [-0.00034, 1.58726, 0.04308], tail: [-0.00034, 2.04520, 0.04308]}
  - {name: clavicle.L, parent: chest, head: [0.06329, 1.41018, 0.06368], tail: [0.11744, 1.44321, 0.05983]}
  - {name: upperarm.L, parent: clavicle.L, head: [0.11744, 1.44321, 0.05983], tail: [0.33441, 1.44321, 0.05607]}
  - {name: lowerarm.L, parent: upperarm.L, head: [0.33441, 1.44321, 0.05607], tail: [0.56739, 1.44417, 0.09152]}
  - {name: hand.L, parent: lowerarm.L, head: [0.56739, 1.44417, 0.09152], tail: [0.59456, 1.44476, 0.09281]}
  - {name: upperleg.L, parent: hips, head: [0.09686, 1.03693, 0.04506], tail: [0.09686, 0.55698, 0.08740]}
  - {name: lowerleg.L, parent: upperleg.L, head: [0.09686, 0.55698, 0.08740], tail: [0.09686, 0.02275, 0.06210]}
  - {name: foot.L, parent: lowerleg.L, head: [0.09686, 0.02275, 0.06210], tail: [0.09686, 0.00689, 0.30751]}
  - {name: clavicle.R, parent: chest, head: [-0.06329, 1.41018, 0.06368], tail: [-0.11744, 1.44321, 0.05983]}
  - {name: upperarm.R, parent: clavicle.R, head: [-0.11744, 1.44321, 0.05983], tail: [-0.33441, 1.44321, 0.05607]}
  - {name: lowerarm.R, parent: upperarm.R, head: [-0.33441, 1.44321, 0.05607], tail: [-0.56739, 1.44417, 0.09152]}
  - {name: hand.R, parent: lowerarm.R, head: [-0.56739, 1.44417, 0.09152], tail: [-0.59456, 1.44476, 0.09281]}
  - {name: upperleg.R, parent: hips, head: [-0.09686, 1.03693, 0.04506], tail: [-0.09686, 0.55698, 0.08740]}
  - {name: lowerleg.R, parent: upperleg.R, head: [-0.09686, 0.55698, 0.08740], tail: [-0.09686, 0.02275, 0.06210]}
  - {name: foot.R, parent: lowerleg.R, head: [-0.09686, 0.02275, 0.06210], tail: [-0.09686, 0.00689, 0.30751]}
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
  NECK: {joint: chest, position: [0.00000, 1.44321, 0.05983]}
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
