"""pyserial URL handlers of rigidfold: ``grblemu://`` (see :mod:`.protocol_grblemu`).

:func:`rig.transport.open_port` registers this package in
``serial.protocol_handler_packages``; other programs can do the same.
"""
