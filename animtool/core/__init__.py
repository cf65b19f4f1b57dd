"""Math and the data model, no file formats: quaternions, transforms, skeletons, clips, assets;
the rig (``rig``), chains and legs (``chain``, ``legs``), IK solvers (``ik``), targets and aiming
(``target``, ``aim``), locomotion (``locomotion``: character frame, phase, velocity), motion
matching (``matching``), blend curves, inertialization and state blends (``curves``,
``inertialize``, ``state_blend``). The passes stand on these; none imports another pass."""
