"""The paper's printed equations as data, the checks against the derivation, the report.

Verdicts say what they claim and how they decide it (:mod:`derive.verify.verdict`).
Depends on the model, the controllers and the symbolic tools; never on code generation.
"""
