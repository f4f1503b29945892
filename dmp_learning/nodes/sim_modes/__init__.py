"""The ``sim`` node's modes, one class each (:mod:`dmp_learning.nodes.sim` imports only the running one's module):
``batch``, ``controller`` (realtime) and ``teach``.  Not nodes themselves: every module of ``nodes/`` is."""
