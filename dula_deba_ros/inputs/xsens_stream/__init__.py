"""Live Xsens MVN input: the MVN real-time network streaming protocol (UDP), no ROS.

:mod:`.protocol` parses and encodes the datagrams; :mod:`.decoder` joins split datagrams into
samples, counts lost, reordered and malformed ones and maps each pose sample to the canonical
joints through the MVN body mapping that the MVNX reader uses.
"""
