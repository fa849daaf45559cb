//! What the sound model needs to know of a backend's scene, in one engine-neutral description,
//! made once per scene by the backend (`aurl-sim` makes it from a compiled MuJoCo model).
//!
//! Frame conventions, for the description and for the contact events a backend hands over
//! (`aurl_gym::ContactEvents`): lengths in metres, one right-handed world frame with z up;
//! a body's pose is its origin's position in the world and the row-major 3 x 3 rotation that
//! maps the body's frame to the world's (MuJoCo's `xmat`); an event's position is in the world
//! frame at the moment of contact, and its body indices index [`SoundScene::bodies`] (so the
//! events' `bodies` names are this list's names, in its order).

/// One body: its name (the sound file's patterns match it), whether it is fixed to the world
/// (the work cell's parts; tool and loose parts move), and its pose at the reference state.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneBody {
    pub name: String,
    pub fixed: bool,
    pub position: [f64; 3],
    pub rotation: [f64; 9],
}

/// A named site (where a microphone can be mounted): the body it is on and its position in
/// the world at the reference state.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneSite {
    pub name: String,
    pub body: usize,
    pub position: [f64; 3],
}

/// A scene as the sound model sees it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SoundScene {
    pub bodies: Vec<SceneBody>,
    pub sites: Vec<SceneSite>,
}

impl SoundScene {
    /// The body's pose: position and rotation (body to world).
    pub fn pose(&self, body: usize) -> ([f64; 3], [f64; 9]) {
        let b = &self.bodies[body];
        (b.position, b.rotation)
    }

    /// The site called `name`.
    pub fn site(&self, name: &str) -> Option<&SceneSite> {
        self.sites.iter().find(|s| s.name == name)
    }
}
