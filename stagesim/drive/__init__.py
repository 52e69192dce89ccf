"""Piezo stack drive (voltage or charge amplifier, current limit, Prandtl-Ishlinskii hysteresis).

``hysteresis`` is the pure-Python reference of the law of the compiled MuJoCo actuator plugin
``stagesim.piezo`` (``stagesim/plugins/piezo/``); ``plugin`` puts it (and optionally the IRC controller)
on a stage model; ``loop`` runs the hysteresis-loop experiment of Yong et al. 2009, Fig. 8; ``cli`` is
``stagesim drive``. Import the submodules directly: this package imports nothing eagerly. See
docs/drive.md.
"""
