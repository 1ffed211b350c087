"""What runs episodes and writes their results, shared by the baselines' reproduction, training and the app.

======================  ==========================================================================
module                  job
======================  ==========================================================================
:mod:`.evaluation`      runs any ``predict`` policy on batches of seeded scenarios; one accumulator
:mod:`.outputs`         run folders, atomic writes, locks: nothing a user wrote is lost
:mod:`.video`           frames to MP4 (the ``video`` extra)
:mod:`.plotting`        trajectory figures (the ``plot`` extra)
======================  ==========================================================================

The env package (:mod:`arm_nav_env`) holds the env only; it never imports this one.
"""
