__version__ = "0.3.0"  # 0.3: footfalls read against the CPG (gait_quality), the neural gait (cpg_*); 0.2: the MuJoCo C engine (outputs of older versions do not resume)
