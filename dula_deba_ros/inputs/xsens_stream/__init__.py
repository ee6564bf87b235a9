"""Live Xsens MVN input: the MVN real-time network streaming protocol (UDP), no ROS.

:mod:`.protocol` parses and encodes the datagrams; :mod:`.decoder` joins split datagrams into
samples and counts lost, reordered and malformed ones. A pose sample's segments map to the
canonical joints through the MVN body mapping that the MVNX reader uses
(:func:`dula_deba_ros.inputs.mvn_body.canonical_from_segments`).
"""

# MVN's default streaming port (spec section 2.3: 9 = X, M = 6, E = 3, from the XME API).
DEFAULT_PORT = 9763
# Where `dula-deba stream` sends by default: this machine.
DEFAULT_HOST = '127.0.0.1'
