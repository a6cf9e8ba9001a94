"""What a rollout means: strides and gait names (:mod:`.gait`), sliding windows (:mod:`.windows`) and the
per-set table (:mod:`.summary`). Imports engines and below.
"""
