"""The model: parameters (Table 1), the CPG network (Eqs. 1-7), the PD laws and feedback (Eqs. 8-10), the
one controller that composes them, and parameters over time. Imports only quadgait's base modules.
"""
