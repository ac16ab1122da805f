"""pa10_tuning: choose, certify and validate the gains of the RMRC + joint-velocity PI controller.

The pipeline, one module per stage: :mod:`robot` and :mod:`model` (the arm), :mod:`bounds` (model
constants), then the certificate, synthesis, simulation and report stages.
"""

__version__ = "0.1.0"
