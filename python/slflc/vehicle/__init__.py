"""Flying over MAVLink: the offboard runtime (``slflc fly``) and a simulated vehicle that speaks
MAVLink to rehearse it (``slflc sitl``)."""
