# 0.4: assets inside the package (quadgait.resources); the recorded swing follows SimConfig.swing_rule;
# schedules carry their body; the public env (reset/step).
# 0.3: footfalls read against the CPG (gait_quality), the neural gait (cpg_*), the atlas;
# 0.2: the MuJoCo C engine. Outputs of older versions do not resume.
__version__ = "0.5.0"
