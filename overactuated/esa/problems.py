"""The classic robust pole-assignment test problems (under-actuated, m < n).

Used by the tests and ``benchmarks/esa_underactuated.py``; also handy for users
comparing pole-placement methods. Each entry is ``(A, B, poles)``.

KNV1, KNV2: Kautsky, Nichols and Van Dooren (1985), "Robust pole assignment in
linear state feedback", Int. J. Control 41(5), examples 1 and 2 (KNV1 is also
the example of scipy's place_poles test-suite). BN3-BN6: Byers and Nash (1989),
"Approaches to robust pole assignment", Int. J. Control 49(1), examples 3-6.
Data as transcribed in the Modelica_LinearSystems2 test-suite
(Tests/Design/data_Kautsky1.mo, data_Kautsky2.mo, data_Byers3.mo ... data_Byers6.mo).
"""

import numpy as np

_D1 = np.diag([1, 10, 0.1, 0.1, 10])
_D2 = np.diag([1, 0.1, 10, 10, 0.1])
CLASSIC = {
    "KNV1": (
        np.array([[1.38, -0.2077, 6.715, -5.676], [-0.5814, -4.29, 0.0, 0.675],
                  [1.067, 4.273, -6.654, 5.893], [0.048, 4.273, 1.343, -2.104]]),
        np.array([[0.0, 0.0], [5.679, 0.0], [1.136, -3.146], [1.136, 0.0]]),
        np.array([-0.2, -0.5, -5.0566, -8.6659])),
    "KNV2": (
        np.array([[-0.1094, 0.0628, 0.0, 0.0, 0.0], [1.306, -2.132, 0.9807, 0.0, 0.0],
                  [0.0, 1.595, -3.149, 1.547, 0.0], [0.0, 0.0355, 2.632, -4.257, 1.855],
                  [0.0, 0.00227, 0.0, 0.1636, -0.1625]]),
        np.array([[0.0, 0.0], [0.0638, 0.0], [0.0838, -0.1396], [0.1004, -0.206],
                  [0.0063, -0.0128]]),
        np.array([-0.2, -0.5, -1.0, -1.0 + 1j, -1.0 - 1j])),
    "BN3": (
        np.array([[-65.0, 65.0, -19.5, 19.5], [0.1, -0.1, 0.0, 0.0], [1.0, 0.0, -0.5, -1.0],
                  [0.0, 0.0, 0.4, 0.0]]),
        np.array([[65.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.4]]),
        np.array([-1.0, -2.0, -3.0, -4.0])),
    "BN4": (
        np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-6.0, -11.0, -6.0]]),
        np.array([[1.0, 1.0], [0.0, 1.0], [1.0, 1.0]]),
        np.array([-1.0, -2.0, -3.0])),
    "BN5": (
        _D1 @ np.array([[-1.29e-1, 0.0, 3.96e-2, 2.5e-2, 1.91e-2],
                        [3.29e-3, 0.0, -7.79e-5, 1.22e-4, -6.21e-1],
                        [7.18e-2, 0.0, -1.0e-1, 8.87e-4, -3.85],
                        [4.11e-2, 0.0, 0.0, -8.22e-2, 0.0],
                        [3.51e-4, 0.0, 3.5e-5, 4.26e-5, -7.43e-2]]) @ _D2,
        _D1 @ np.array([[0.0, 1.39e-3], [0.0, 3.59e-5], [0.0, -9.89e-3], [2.49e-5, 0.0],
                        [0.0, -5.34e-6]]) @ np.diag([1e4, 1e2]),
        np.array([-0.01, -0.02, -0.03, -0.04, -0.05])),
    "BN6": (
        np.array([[5.8765, 9.3456, 4.5634, 9.3520], [6.6526, 0.5867, 3.5829, 0.6534],
                  [0.0, 9.6738, 7.4876, 4.7654], [0.0, 0.0, 6.6784, 2.5678]]),
        np.array([[3.9878, 0.5432], [0.0, 2.765], [0.0, 0.0], [0.0, 0.0]]),
        np.array([-29.4986, -10.0922, 2.5201 + 6.89j, 2.5201 - 6.89j])),
}
