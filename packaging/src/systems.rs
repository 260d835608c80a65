//! The systems the project ships as SSP files: what is in each, wired how, with which
//! values. The SSP writer (`ssp.rs`) turns each into dist/<name>.ssp; every master reads
//! that file, so the wiring exists once.

use cosim::Literal;

/// One component: its name in the system, the model identifier of its FMU, the values it
/// gets (parameters, or start values of unconnected inputs) and an optional step.
pub struct Part {
    pub name: String,
    pub model: &'static str,
    pub values: Vec<(String, Literal)>,
    pub step: Option<f64>,
}

pub struct SystemDef {
    pub name: &'static str,
    pub description: &'static str,
    pub parts: Vec<Part>,
    /// (from component, output, to component, input).
    pub connections: Vec<(String, String, String, String)>,
    pub stop_time: f64,
}

fn part(name: &str, model: &'static str, values: Vec<(&str, Literal)>) -> Part {
    Part {
        name: name.into(),
        model,
        values: values.into_iter().map(|(n, v)| (n.to_owned(), v)).collect(),
        step: None,
    }
}

fn conn(a: &str, av: &str, b: &str, bv: &str) -> (String, String, String, String) {
    (a.into(), av.into(), b.into(), bv.into())
}

pub const PLANT: &str = "SmaFingerPlant";
pub const CONTROLLER: &str = "AnftsmcController";
pub const OBJECT: &str = "GraspObject";
pub const COMMAND: &str = "HandCommand";

/// The finger loop of docs/model-reference.md §2.8, holding a 20° set point (as in Exp. c).
pub fn finger_loop() -> SystemDef {
    SystemDef {
        name: "SmaFingerLoop",
        description: "SMA finger plant with its ANFTSMC/ESMC controller, Jacobi loop of docs/model-reference.md 2.8, set point 20 deg",
        parts: vec![
            part("plant", PLANT, vec![]),
            part(
                "controller",
                CONTROLLER,
                vec![("theta_ref", Literal::Real(20f64.to_radians()))],
            ),
        ],
        connections: vec![
            conn("plant", "theta", "controller", "theta_meas"),
            conn("controller", "current", "plant", "current"),
        ],
        stop_time: 60.0,
    }
}

/// Exp. a (docs/model-reference.md §10): the plant open loop and both observers watching it. The
/// current drives the plant and, as the applied current, both observers (stimuli).
pub fn finger_observers() -> SystemDef {
    let observer = |kind: i64| {
        vec![
            ("kind", Literal::Integer(kind)),
            ("use_current_input", Literal::Boolean(true)),
        ]
    };
    SystemDef {
        name: "SmaFingerObservers",
        description: "SMA finger plant open loop, observed by the VGESO (kind 0) and the LESO (kind 1) of the \
                      controller FMU fed the applied current (docs/model-reference.md 10, Exp. a)",
        parts: vec![
            part("plant", PLANT, vec![]),
            part("vgeso", CONTROLLER, observer(0)),
            part("leso", CONTROLLER, observer(1)),
        ],
        connections: vec![
            conn("plant", "theta", "vgeso", "theta_meas"),
            conn("plant", "theta", "leso", "theta_meas"),
        ],
        stop_time: 100.0,
    }
}

pub const FINGERS: [&str; 5] = ["thumb", "index", "middle", "ring", "little"];
/// docs/model-reference.md §5: the finger inertias [chosen].
pub const J0: [f64; 5] = [6.0e-5, 4.0e-5, 4.5e-5, 4.0e-5, 3.0e-5];

/// The five-finger hand of docs/model-reference.md §5: five plants, five controllers, the grasp
/// command and the grasped object, wired as §5. By default it runs the cylindrical grip
/// of the cylinder.
pub fn hand() -> SystemDef {
    let mut parts = Vec::new();
    let mut connections = Vec::new();
    for (i, f) in FINGERS.iter().enumerate() {
        let n = i + 1;
        let (p, c) = (format!("plant_{f}"), format!("ctrl_{f}"));
        parts.push(part(&p, PLANT, vec![("J0", Literal::Real(J0[i]))]));
        parts.push(part(&c, CONTROLLER, vec![]));
        connections.extend([
            conn(&p, "theta", &c, "theta_meas"),
            conn(&p, "theta", "object", &format!("theta_{n}")),
            conn(&p, "theta", "command", &format!("theta_{n}")),
            conn(&p, "omega", "object", &format!("omega_{n}")),
            conn(&c, "current", &p, "current"),
            conn("object", &format!("tau_{n}"), &p, "tau_ext"),
            conn(
                "object",
                &format!("contact_{n}"),
                "command",
                &format!("contact_{n}"),
            ),
            conn("command", &format!("theta_ref_{n}"), &c, "theta_ref"),
        ]);
    }
    parts.push(part(
        "command",
        COMMAND,
        vec![("posture", Literal::Integer(3))],
    ));
    parts.push(part(
        "object",
        OBJECT,
        vec![("object", Literal::Integer(1))],
    ));
    SystemDef {
        name: "SmaHand",
        description: "The five-finger SMA prosthetic hand of docs/model-reference.md 5: five plants, five ANFTSMC controllers, the \
                      grasp command and the grasped object (by default the cylindrical grip of the 63 mm cylinder)",
        parts,
        connections,
        stop_time: 15.0,
    }
}

pub const ACTUATOR: &str = "SmaWireActuator";
/// The foreign hand model the wire-hand system is shipped with (a PythonFMU, built by
/// tests/foreign/build_mechanics.py), a placeholder for a user's own.
pub const MECHANICS: &str = "HandMechanics";

/// The hand driven through the wire alone: five SmaWireActuator FMUs pull the joints of a
/// hand-mechanics FMU of another tool (the placeholder for a user's own), with the
/// controllers, the command and the object of SmaHand. Controllers, command and object
/// step at 5 ms whatever the base step (OSP step hints), so that at a base step of 1 ms or
/// 0.5 ms only the wire-mechanics coupling steps faster.
pub fn wire_hand() -> SystemDef {
    let mut parts = vec![part("mechanics", MECHANICS, vec![])];
    let mut connections = Vec::new();
    for (i, f) in FINGERS.iter().enumerate() {
        let n = i + 1;
        let (a, c) = (format!("act_{f}"), format!("ctrl_{f}"));
        parts.push(part(&a, ACTUATOR, vec![]));
        let mut ctrl = part(&c, CONTROLLER, vec![]);
        ctrl.step = Some(sma_physics::TS);
        parts.push(ctrl);
        connections.extend([
            conn("mechanics", &format!("x_tendon_{n}"), &a, "x_tendon"),
            conn("mechanics", &format!("v_tendon_{n}"), &a, "v_tendon"),
            conn(&a, "F_wire", "mechanics", &format!("F_wire_{n}")),
            conn(&c, "current", &a, "current"),
            conn("mechanics", &format!("theta_{n}"), &c, "theta_meas"),
            conn(
                "mechanics",
                &format!("theta_{n}"),
                "object",
                &format!("theta_{n}"),
            ),
            conn(
                "mechanics",
                &format!("theta_{n}"),
                "command",
                &format!("theta_{n}"),
            ),
            conn(
                "mechanics",
                &format!("omega_{n}"),
                "object",
                &format!("omega_{n}"),
            ),
            conn(
                "object",
                &format!("tau_{n}"),
                "mechanics",
                &format!("tau_ext_{n}"),
            ),
            conn(
                "object",
                &format!("contact_{n}"),
                "command",
                &format!("contact_{n}"),
            ),
            conn("command", &format!("theta_ref_{n}"), &c, "theta_ref"),
        ]);
    }
    let mut command = part("command", COMMAND, vec![("posture", Literal::Integer(3))]);
    command.step = Some(sma_physics::TS);
    let mut object = part("object", OBJECT, vec![("object", Literal::Integer(1))]);
    object.step = Some(sma_physics::TS);
    parts.push(command);
    parts.push(object);
    SystemDef {
        name: "SmaWireHand",
        description: "The five-finger hand driven through the wire alone: five SmaWireActuator FMUs pull the joints \
                      of HandMechanics, a hand model of another tool (a placeholder for your own), with the ANFTSMC \
                      controllers, the grasp command and the object of SmaHand (cylindrical grip of the cylinder)",
        parts,
        connections,
        stop_time: 15.0,
    }
}

/// Every system the project ships (a system whose FMUs are not all there is skipped).
pub fn all() -> Vec<SystemDef> {
    vec![finger_loop(), finger_observers(), hand(), wire_hand()]
}
