//! The JSON the live server takes and gives (docs/live.md): the control
//! actions of `POST /api/control`, parsed into [`Control`] with an error
//! that says what was wrong, never a panic.

use serde::Deserialize;
use serde_json::Value;

/// The largest request body read (a control message is a few hundred
/// bytes; anything near this is not one).
pub const MAX_BODY: usize = 64 * 1024;

/// One control action (`{"action": ...}`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(tag = "action", rename_all = "snake_case", deny_unknown_fields)]
pub enum Control {
    Pause,
    Resume,
    /// Run `cycles` cycles, then pause.
    Step {
        cycles: u64,
    },
    /// Hold the nodes of `rect` (`[x0, y0, x1, y1]`, inclusive, clipped to
    /// the area) at output `value`.
    Clamp {
        area: String,
        rect: [i64; 4],
        value: f32,
    },
    /// Release the clamps of `area` (only the nodes of `rect` when given).
    Release {
        area: String,
        #[serde(default)]
        rect: Option<[i64; 4]>,
    },
    /// Learning of class `LINK.CLASS` on or off.
    Learning {
        class: String,
        on: bool,
    },
    /// Cycling (node updates) of an area on or off.
    Cycling {
        area: String,
        on: bool,
    },
    /// Set the model value at `path` (as `nsp sweep` and Python's
    /// `Model.set` name it) and carry on from the current state.
    Set {
        path: String,
        value: Value,
    },
    /// Write a checkpoint of the current state into the session's out dir.
    Checkpoint,
    /// Start again at cycle 0, regrown with `seed` (default: the next one).
    Restart {
        #[serde(default)]
        seed: Option<u64>,
    },
    /// The current model (with every change made) as JSON.
    Export,
}

/// Parses a control body; the error is the message of a 400 answer.
pub fn parse_control(body: &[u8]) -> Result<Control, String> {
    let v: Value = serde_json::from_slice(body).map_err(|e| format!("not JSON: {e}"))?;
    let Some(action) = v.get("action").and_then(Value::as_str) else {
        return Err("a control message is an object with a string \"action\"".into());
    };
    let action = action.to_string();
    // serde's `deny_unknown_fields` does not reach the fields of an
    // internally tagged enum's unit variants (`{"action":"pause","x":1}`
    // would pass), so the keys are checked here against each action's.
    if let (Some(fields), Some(obj)) = (fields_of(&action), v.as_object()) {
        if let Some(extra) = obj
            .keys()
            .find(|k| *k != "action" && !fields.contains(&k.as_str()))
        {
            return Err(format!(
                "action \"{action}\" has no field \"{extra}\" (its fields: {})",
                if fields.is_empty() {
                    "none".to_string()
                } else {
                    fields.join(", ")
                }
            ));
        }
    }
    serde_json::from_value(v).map_err(|e| format!("action \"{action}\": {e}"))
}

/// The fields each action takes besides `action` (None: not an action,
/// left to serde's message).
fn fields_of(action: &str) -> Option<&'static [&'static str]> {
    Some(match action {
        "pause" | "resume" | "checkpoint" | "export" => &[],
        "step" => &["cycles"],
        "clamp" => &["area", "rect", "value"],
        "release" => &["area", "rect"],
        "learning" => &["class", "on"],
        "cycling" => &["area", "on"],
        "set" => &["path", "value"],
        "restart" => &["seed"],
        _ => return None,
    })
}

/// Which stage each area a client shows (`POST /api/view`): the areas not
/// named are hidden and not sent to it.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewRequest {
    pub client: u64,
    pub areas: std::collections::BTreeMap<String, String>,
}

/// The nodes of `rect` (inclusive corners in either order) clipped to a
/// `width` x `height` area, as indices `y * width + x`.
pub fn rect_nodes(rect: [i64; 4], width: usize, height: usize) -> Vec<usize> {
    let [x0, y0, x1, y1] = rect;
    let (xa, xb) = (x0.min(x1).max(0), x0.max(x1).min(width as i64 - 1));
    let (ya, yb) = (y0.min(y1).max(0), y0.max(y1).min(height as i64 - 1));
    let mut nodes = Vec::new();
    for y in ya..=yb {
        for x in xa..=xb {
            nodes.push(y as usize * width + x as usize);
        }
    }
    nodes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_action_of_the_issue() {
        let ok = [
            (r#"{"action":"pause"}"#, Control::Pause),
            (r#"{"action":"resume"}"#, Control::Resume),
            (
                r#"{"action":"step","cycles":5}"#,
                Control::Step { cycles: 5 },
            ),
            (
                r#"{"action":"clamp","area":"a","rect":[0,1,2,3],"value":0.5}"#,
                Control::Clamp {
                    area: "a".into(),
                    rect: [0, 1, 2, 3],
                    value: 0.5,
                },
            ),
            (
                r#"{"action":"release","area":"a"}"#,
                Control::Release {
                    area: "a".into(),
                    rect: None,
                },
            ),
            (
                r#"{"action":"learning","class":"l.c","on":false}"#,
                Control::Learning {
                    class: "l.c".into(),
                    on: false,
                },
            ),
            (
                r#"{"action":"set","path":"neuron.decay","value":0.2}"#,
                Control::Set {
                    path: "neuron.decay".into(),
                    value: Value::from(0.2),
                },
            ),
            (r#"{"action":"checkpoint"}"#, Control::Checkpoint),
        ];
        for (text, want) in ok {
            assert_eq!(parse_control(text.as_bytes()).unwrap(), want, "{text}");
        }
    }

    #[test]
    fn refuses_what_is_not_an_action() {
        for bad in [
            "",
            "[]",
            "{",
            r#"{"action":"fly"}"#,
            r#"{"action":5}"#,
            r#"{"action":"step"}"#,
            r#"{"action":"step","cycles":-1}"#,
            r#"{"action":"pause","extra":1}"#,
            r#"{"action":"clamp","area":"a","rect":[0,1,2],"value":1}"#,
        ] {
            assert!(parse_control(bad.as_bytes()).is_err(), "{bad}");
        }
    }

    #[test]
    fn rect_nodes_clips_and_orders_corners() {
        assert_eq!(rect_nodes([1, 0, 0, 1], 3, 2), vec![0, 1, 3, 4]);
        assert_eq!(rect_nodes([-5, -5, 0, 0], 3, 2), vec![0]);
        assert!(rect_nodes([5, 5, 9, 9], 3, 2).is_empty());
        assert_eq!(rect_nodes([2, 1, 2, 1], 3, 2), vec![5]);
    }
}
