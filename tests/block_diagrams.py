"""Answers built as python-control block diagrams, the second route exercises 4 and 6 accept.

Each is the source of an answer cell as a student writes it: `control.nlsys` blocks joined by
`control.interconnect` and run by `control.input_output_response`, the analogue of the lab's
Simulink diagram. The tests grade them in-process (tests/test_checks.py) and on real nbgrader
(tests/test_nbgrader_roundtrip.py), next to the solutions' own right-hand sides.
"""

SIMULATE_SATURATED = '''
STATES = ["r", "v", "phi", "omega"]


def simulate_saturated(p, K, x0, u_max, t):
    """The saturated loop as three blocks: plant, gain, saturation."""
    plant = control.nlsys(
        lambda _t, x, u, params: pendlab.dynamics(x, u[0], p),
        None,
        inputs=["u"],
        states=STATES,
        outputs=STATES,
        name="plant",
    )
    gain = control.nlsys(
        None,
        lambda _t, x, state, params: -np.asarray(K).reshape(1, 4) @ state,
        inputs=STATES,
        outputs=["u_cmd"],
        name="gain",
    )
    saturation = control.nlsys(
        None,
        lambda _t, x, u_cmd, params: np.clip(u_cmd, -u_max, u_max),
        inputs=["u_cmd"],
        outputs=["u"],
        name="saturation",
    )
    loop = control.interconnect(
        [plant, gain, saturation], inputs=[], outputs=STATES + ["u"], name="loop"
    )
    def falls(_t, x):
        return np.pi / 2 - abs(x[2])

    falls.terminal = True  # the response then ends at the fall: fewer columns
    response = control.input_output_response(
        loop, t, 0.0, X0=x0, solve_ivp_kwargs={"rtol": 1e-8, "atol": 1e-10, "events": falls}
    )
    return response.outputs[:4], response.outputs[4]
'''

SIMULATE_OUTPUT_FEEDBACK = '''
STATES = ["r", "v", "phi", "omega"]
ESTIMATES = ["r_hat", "v_hat", "phi_hat", "omega_hat"]


def simulate_output_feedback(p, K, L, x0, t, w, eta):
    """The observed loop as blocks: plant, sensors, observer, gain and two summing junctions."""
    sys = pendlab.linearize(p)
    A, B, C = sys.A, sys.B, sys.C
    K = np.asarray(K).reshape(1, 4)
    L = np.asarray(L).reshape(4, 2)
    plant = control.nlsys(
        lambda _t, x, u, params: pendlab.dynamics(x, u[0], p),
        None,
        inputs=["F"],
        states=STATES,
        outputs=STATES,
        name="plant",
    )
    sensors = control.ss(
        [], [], [], np.hstack([C, np.eye(2)]),
        inputs=STATES + ["eta_r", "eta_phi"], outputs=["y_r", "y_phi"], name="sensors",
    )
    observer = control.ss(
        A - L @ C, np.hstack([B, L]), np.eye(4), 0,
        inputs=["u", "y_r", "y_phi"], outputs=ESTIMATES, name="observer",
    )
    gain = control.ss([], [], [], -K, inputs=ESTIMATES, outputs=["u"], name="gain")
    actuator = control.summing_junction(inputs=["u", "w"], output="F", name="actuator")
    loop = control.interconnect(
        [plant, sensors, observer, gain, actuator],
        inputs=["w", "eta_r", "eta_phi"],
        outputs=STATES + ESTIMATES + ["F"],
    )
    response = control.input_output_response(
        loop,
        t,
        np.vstack([w, eta]),
        X0=np.concatenate([x0, np.zeros(4)]),
        solve_ivp_kwargs={"rtol": 1e-7, "atol": 1e-9},
    )
    Y = response.outputs
    return Y[:4], Y[4:8], Y[8]
'''
