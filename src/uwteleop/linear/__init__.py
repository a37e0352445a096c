"""Frequency-domain analysis of the teleoperator with python-control objects (Sec. 4-5 of the paper).

- :func:`dob_transfer_functions`: Q(s) and G_fq, G_vq, G_hq of the master's disturbance observer
  (eqs. 29-32).
"""

from __future__ import annotations

from .dob import dob_transfer_functions, q_filter

__all__ = ["dob_transfer_functions", "q_filter"]
