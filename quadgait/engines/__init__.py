"""The engines' contract (:mod:`.common`: SimConfig, Recording, Rollout, the fall and load rules), the fused
MJX step (:mod:`.mjx`), MuJoCo C in threads (:mod:`.mujoco_c`) and the batched entry point
(:mod:`.simulate`). Imports model, body and inputs.
"""
