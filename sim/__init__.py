"""MuJoCo model of a sheet as hinged metal panels (issue 7; needs the ``sim`` extra)."""
