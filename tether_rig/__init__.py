"""The rig's contract, the bottom layer that the plant, the controller, the recorder and the
tools share: node and topic names, the state order, the project's error types, the
parameter tables with their coercion and params-file reader, the message conversion and the
seal of the tension commands (``pairing``). It imports nothing from ``tether_sim``,
``tether_controller`` or ``tether_hil``.
"""
