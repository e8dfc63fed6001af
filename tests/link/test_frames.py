import numpy as np
import pymap3d

from dgf_mav.link.frames import Geodetic, MissionFrame, to_mission

ORIGIN = Geodetic(47.397742, 8.545594, 488.0)


def test_vehicle_origins_offset_into_the_mission_frame() -> None:
    frame = MissionFrame(ORIGIN)
    # Three PX4 instances, EKF origins 6 m apart east, all reporting local x, y = 0.
    origins = [pymap3d.ned2geodetic(0.0, 6.0 * k, 0.0, ORIGIN.lat, ORIGIN.lon, ORIGIN.alt) for k in range(3)]
    offsets = np.array([frame.offset_from_origin(Geodetic(*o)) for o in origins])
    local = np.array([[0.0, 0.0, -10.0], [1.0, 0.0, -10.0], [0.0, -2.0, -12.0]])
    q, alt = to_mission(local, offsets)
    np.testing.assert_allclose(q, [[0.0, 0.0], [1.0, 6.0], [0.0, 10.0]], atol=1e-6)
    np.testing.assert_allclose(alt, [10.0, 10.0, 12.0], atol=1e-6)


def test_home_reference_gives_the_same_offset_as_the_origin() -> None:
    frame = MissionFrame(ORIGIN)
    ekf = Geodetic(*pymap3d.ned2geodetic(30.0, -20.0, 1.0, ORIGIN.lat, ORIGIN.lon, ORIGIN.alt))
    home_local = np.array([2.0, 3.0, -0.5])
    home = Geodetic(*pymap3d.ned2geodetic(*home_local, ekf.lat, ekf.lon, ekf.alt))
    np.testing.assert_allclose(frame.offset_from_reference(home, home_local), frame.offset_from_origin(ekf), atol=1e-3)
    np.testing.assert_allclose(frame.offset_from_origin(ekf), [30.0, -20.0, 1.0], atol=1e-6)
