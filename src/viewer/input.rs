//! What the viewer can be told: [`Action`]s, from keys and the mouse or from a script
//! (`view --keys "v,v,c"`), and the key help.

use crate::error::{Error, Result};
use crate::tools::views::View;

/// One thing the viewer does between frames.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Action {
    /// The next (`true`) or previous view.
    StepView(bool),
    ShowView(View),
    /// Culling: auto, none, tiled, clustered, auto, ...
    Culling,
    /// The culling budget (light_error, or light_cutoff where that is set) times 4, or / 4.
    Budget(bool),
    /// Phong <-> Blinn-Phong.
    Specular,
    /// f32 -> f16 -> f64 -> f32 lighting, skipping what the device lacks.
    Precision,
    /// Every light cloud's count doubled (`true`) or halved.
    Lights(bool),
    /// Animation play / pause.
    Play,
    ResetCamera,
    /// Move along the view, right and up by steps (W/S, D/A, E/Q).
    Fly(i8, i8, i8),
    /// Zoom steps toward the target (wheel; + and -).
    Zoom(f64),
    /// A drag in pixels: orbit (left button) or look (right button).
    Orbit(f64, f64),
    Look(f64, f64),
    /// Ask the window for this inner size (scripts: test a resize mid-run).
    Resize(u32, u32),
    /// Nothing: a frame passes (scripts).
    Wait,
    Help,
    Quit,
}

/// The key help, printed at start and on `h`.
pub const HELP: &str = "\
keys: v / shift+v next / previous view, 1-8 a view (lit, position, normal, material, object,
      lights, bound, tiles); c culling; ] / [ budget x4 / /4; b Phong / Blinn-Phong;
      p precision; l / k light clouds x2 / /2; space play / pause; r reset camera;
      w a s d q e fly; + / - or wheel zoom; left drag orbit, right drag look; h help; esc quit";

/// The action of a key, by the name [`parse_script`] uses (`"v"`, `"shift+v"`, `"space"`,
/// ...); `None` for keys the viewer does not use.
pub fn key_action(name: &str) -> Option<Action> {
    let view = |k: usize| View::ALL.get(k).map(|&v| Action::ShowView(v));
    Some(match name {
        "v" => Action::StepView(true),
        "shift+v" => Action::StepView(false),
        "c" => Action::Culling,
        "]" => Action::Budget(true),
        "[" => Action::Budget(false),
        "b" => Action::Specular,
        "p" => Action::Precision,
        "l" => Action::Lights(true),
        "k" => Action::Lights(false),
        "space" => Action::Play,
        "r" => Action::ResetCamera,
        "w" => Action::Fly(1, 0, 0),
        "s" => Action::Fly(-1, 0, 0),
        "d" => Action::Fly(0, 1, 0),
        "a" => Action::Fly(0, -1, 0),
        "e" => Action::Fly(0, 0, 1),
        "q" => Action::Fly(0, 0, -1),
        "+" | "=" => Action::Zoom(1.0),
        "-" => Action::Zoom(-1.0),
        "h" => Action::Help,
        "esc" => Action::Quit,
        d if d.len() == 1 && d.as_bytes()[0].is_ascii_digit() && d != "0" => {
            return view(d.as_bytes()[0] as usize - b'1' as usize)
        }
        _ => return None,
    })
}

/// A script: comma-separated key names (as [`key_action`] reads them) and `wait`,
/// `resize:WxH`, `orbit:DX:DY`, `look:DX:DY` (pixels), `view:NAME`. One entry per frame.
pub fn parse_script(text: &str) -> Result<Vec<Action>> {
    let bad = |entry: &str, why: &str| {
        Error::Invalid(format!("--keys entry {entry:?}: {why} (h lists the keys)"))
    };
    let number = |entry: &str, t: &str| {
        t.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| bad(entry, "needs finite numbers"))
    };
    text.split(',')
        .map(str::trim)
        .map(|entry| {
            let parts: Vec<&str> = entry.split(':').collect();
            match parts.as_slice() {
                [""] => Err(bad(entry, "empty entry")),
                ["wait"] => Ok(Action::Wait),
                ["view", name] => Ok(Action::ShowView(View::parse(name)?)),
                ["orbit", dx, dy] => Ok(Action::Orbit(number(entry, dx)?, number(entry, dy)?)),
                ["look", dx, dy] => Ok(Action::Look(number(entry, dx)?, number(entry, dy)?)),
                ["resize", size] => {
                    let wh: Vec<Option<u32>> = size.split('x').map(|t| t.parse().ok()).collect();
                    match wh.as_slice() {
                        [Some(w), Some(h)] if *w > 0 && *h > 0 && *w <= 16384 && *h <= 16384 => {
                            Ok(Action::Resize(*w, *h))
                        }
                        _ => Err(bad(entry, "resize:WxH needs 1 to 16384 pixels each")),
                    }
                }
                [key] => key_action(key).ok_or_else(|| bad(entry, "no such key")),
                _ => Err(bad(entry, "unknown entry")),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scripts_read_keys_and_script_entries() {
        let a = parse_script(
            "v, shift+v,3,c,],[,b,p,l,k,space,r,w,+,wait,resize:320x200,orbit:10:-5,view:bound,esc",
        )
        .unwrap();
        assert_eq!(a[0], Action::StepView(true));
        assert_eq!(a[1], Action::StepView(false));
        assert_eq!(a[2], Action::ShowView(View::Normal));
        assert_eq!(a[15], Action::Resize(320, 200));
        assert_eq!(a[16], Action::Orbit(10.0, -5.0));
        assert_eq!(a[17], Action::ShowView(View::Bound));
        assert_eq!(a.last(), Some(&Action::Quit));
        for bad in [
            "",
            "v,,v",
            "x",
            "9",
            "0",
            "resize:0x10",
            "resize:10",
            "orbit:1",
            "orbit:nan:1",
            "view:depth",
        ] {
            assert!(parse_script(bad).is_err(), "{bad:?} accepted");
        }
    }
}
