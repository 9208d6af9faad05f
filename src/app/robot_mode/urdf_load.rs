//! Loading a URDF arm into the app: natively from a path (typed into the robot panel, or
//! a `.urdf` file dropped on the window), in the browser from `?urdf=URL`. Meshes are
//! looked up with [`mesh_candidates`] (relative to the URDF, `package://` against its
//! folder, its parents and the package paths); the first candidate that reads is used.
//! In the browser each candidate is fetched in turn, so loading runs over several frames:
//! [`UrdfLoader::poll`] hands the finished scene over once.

use std::collections::BTreeMap;
use std::sync::Arc;

use super::urdf_view::UrdfScene;
use crate::robot::urdf::ChainSpec;
use crate::robot::visual::{MeshFile, MeshFiles, arm_from_urdf, mesh_candidates, urdf_folder};

/// A URDF's text and where it came from, with its meshes' bytes, to a scene; the error
/// says what is wrong with the URDF (naming `source`).
pub fn scene_from(text: &str, source: &str, files: &MeshFiles) -> Result<UrdfScene, String> {
    let (arm, visuals) =
        arm_from_urdf(text, &ChainSpec::default(), source).map_err(|e| format!("{source}: {e}"))?;
    Ok(UrdfScene::new(Arc::new(arm), visuals, files))
}

/// Each mesh of a URDF read with `read` from the first candidate that gives bytes.
pub fn read_meshes(
    text: &str,
    source: &str,
    package_paths: &[String],
    mut read: impl FnMut(&str) -> Option<Vec<u8>>,
) -> Result<MeshFiles, String> {
    let (_, visuals) =
        arm_from_urdf(text, &ChainSpec::default(), source).map_err(|e| format!("{source}: {e}"))?;
    let folder = urdf_folder(source);
    let mut files = BTreeMap::new();
    for uri in visuals.mesh_uris() {
        let Ok(tried) = mesh_candidates(uri, &folder, package_paths) else {
            continue;
        };
        let file = tried
            .iter()
            .find_map(|c| read(c))
            .map_or(MeshFile::Missing { tried }, |b| {
                MeshFile::Bytes(Arc::new(b))
            });
        files.insert(uri.to_string(), file);
    }
    Ok(files)
}

/// A URDF file and its meshes from the file system.
#[cfg(not(target_arch = "wasm32"))]
pub fn load_path(path: &str, package_paths: &[String]) -> Result<UrdfScene, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {path}: {e}"))?;
    let files = read_meshes(&text, path, package_paths, |p| std::fs::read(p).ok())?;
    scene_from(&text, path, &files)
}

/// A URDF whose text arrived without a folder (a file dropped in the browser): its meshes
/// cannot be looked up and are drawn as placeholders.
pub fn load_text(text: &str, name: &str) -> Result<UrdfScene, String> {
    scene_from(text, name, &MeshFiles::new())
}

/// What the robot panel's URDF loader holds between frames.
#[derive(Default)]
pub struct UrdfLoader {
    /// The path (native) or URL the panel's field shows.
    pub path: String,
    /// Package paths for `package://` URIs, separated by ':' or ';' (the panel's field).
    pub package_paths: String,
    /// What is being loaded (shown as "loading …").
    pub loading: Option<String>,
    /// The last load's error, shown in the panel.
    pub error: Option<String>,
    #[cfg(target_arch = "wasm32")]
    pending: std::rc::Rc<std::cell::RefCell<Option<Result<UrdfScene, String>>>>,
}

impl UrdfLoader {
    /// The package paths from the panel's field.
    pub fn package_path_list(&self) -> Vec<String> {
        self.package_paths
            .split([':', ';'])
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(String::from)
            .collect()
    }

    /// Start loading `path_or_url`: at once natively (the result is returned), in the
    /// background in the browser (see [`UrdfLoader::poll`]).
    pub fn start(
        &mut self,
        path_or_url: &str,
        ctx: &eframe::egui::Context,
    ) -> Option<Result<UrdfScene, String>> {
        self.path = path_or_url.to_string();
        self.error = None;
        #[cfg(not(target_arch = "wasm32"))]
        {
            let _ = ctx;
            Some(load_path(path_or_url, &self.package_path_list()))
        }
        #[cfg(target_arch = "wasm32")]
        {
            self.loading = Some(path_or_url.to_string());
            let url = path_or_url.to_string();
            let packages = self.package_path_list();
            let slot = self.pending.clone();
            let ctx = ctx.clone();
            wasm_bindgen_futures::spawn_local(async move {
                let r = web::load_url(&url, &packages).await;
                *slot.borrow_mut() = Some(r);
                ctx.request_repaint();
            });
            None
        }
    }

    /// A load finished since the last call (browser; natively loads finish in
    /// [`UrdfLoader::start`]).
    pub fn poll(&mut self) -> Option<Result<UrdfScene, String>> {
        #[cfg(target_arch = "wasm32")]
        {
            let r = self.pending.borrow_mut().take();
            if r.is_some() {
                self.loading = None;
            }
            r
        }
        #[cfg(not(target_arch = "wasm32"))]
        None
    }
}

#[cfg(target_arch = "wasm32")]
mod web {
    use super::{UrdfScene, read_meshes, scene_from};
    use crate::app::shell::web::fetch_bytes as fetch;
    use crate::robot::urdf::ChainSpec;
    use crate::robot::visual::{arm_from_urdf, mesh_candidates, urdf_folder};

    /// The URDF at `url` and its meshes, each candidate fetched in turn.
    pub(super) async fn load_url(url: &str, packages: &[String]) -> Result<UrdfScene, String> {
        let bytes = fetch(url).await?;
        let text = String::from_utf8(bytes).map_err(|_| format!("{url}: not UTF-8 text"))?;
        let (_, visuals) =
            arm_from_urdf(&text, &ChainSpec::default(), url).map_err(|e| format!("{url}: {e}"))?;
        let folder = urdf_folder(url);
        let mut got = std::collections::BTreeMap::new();
        for uri in visuals.mesh_uris() {
            for c in mesh_candidates(uri, &folder, packages).unwrap_or_default() {
                if let Ok(b) = fetch(&c).await {
                    got.insert(c, b);
                    break;
                }
            }
        }
        let files = read_meshes(&text, url, packages, |c| got.remove(c))?;
        scene_from(&text, url, &files)
    }
}

impl super::RobotMode {
    /// Load the URDF at `path_or_url` on the next frame (`?urdf=URL`; the URL query is
    /// applied before the first frame has a context).
    pub fn request_urdf(&mut self, path_or_url: &str) {
        self.urdf_request = Some(path_or_url.to_string());
    }

    /// Once a frame: start a requested load, take a finished one, take a `.urdf` file
    /// dropped on the window. What went wrong, and the loaded arm's warnings, are queued
    /// for the banner ([`super::RobotMode::take_messages`]).
    pub fn urdf_frame(&mut self, ctx: &eframe::egui::Context) {
        if let Some(p) = self.urdf_request.take()
            && let Some(r) = self.urdf_loader.start(&p, ctx)
        {
            self.urdf_loaded(r);
        }
        if let Some(r) = self.urdf_loader.poll() {
            self.urdf_loaded(r);
        }
        let dropped = ctx.input(|i| i.raw.dropped_files.clone());
        for f in dropped {
            let name = f
                .path
                .as_ref()
                .map_or(f.name.clone(), |p| p.display().to_string());
            if !name.to_ascii_lowercase().ends_with(".urdf") {
                continue;
            }
            match (&f.path, &f.bytes) {
                (Some(p), _) => self.urdf_request = Some(p.display().to_string()),
                (None, Some(b)) => {
                    let r = std::str::from_utf8(b)
                        .map_err(|_| format!("{name}: not UTF-8 text"))
                        .and_then(|t| load_text(t, &name));
                    self.urdf_loaded(r);
                }
                (None, None) => {}
            }
        }
    }

    /// Take a finished load: the arm becomes the simulation's slave and the robot view's
    /// (its warnings to the banner), or the error is said in the panel and the banner.
    pub fn urdf_loaded(&mut self, r: Result<UrdfScene, String>) {
        self.urdf_loader.loading = None;
        match r {
            Ok(scene) => {
                self.urdf_loader.error = None;
                self.messages.extend(scene.messages());
                self.cam = scene.camera();
                self.model_change = Some(scene.model());
                self.urdf = Some(scene);
            }
            Err(e) => {
                self.messages.push(format!("URDF: {e}"));
                self.urdf_loader.error = Some(e);
            }
        }
    }

    /// The robot panel's URDF section: path or URL, package paths, load, back to the
    /// Teleop-Man; loading, errors, and what the loaded arm is.
    pub fn urdf_panel_ui(&mut self, ui: &mut eframe::egui::Ui) {
        use eframe::egui;
        egui::CollapsingHeader::new("URDF arm")
            .default_open(self.urdf.is_some())
            .show(ui, |ui| {
                ui.horizontal(|ui| {
                    ui.label("URDF");
                    ui.add(
                        egui::TextEdit::singleline(&mut self.urdf_loader.path)
                            .hint_text("path/to/robot.urdf (or drop a .urdf file)")
                            .desired_width(180.0),
                    );
                });
                ui.horizontal(|ui| {
                    ui.label("Packages");
                    ui.add(
                        egui::TextEdit::singleline(&mut self.urdf_loader.package_paths)
                            .hint_text("folders for package:// (':'-separated)")
                            .desired_width(180.0),
                    );
                });
                ui.horizontal(|ui| {
                    let can = !self.urdf_loader.path.trim().is_empty()
                        && self.urdf_loader.loading.is_none();
                    if ui.add_enabled(can, egui::Button::new("Load")).clicked() {
                        self.urdf_request = Some(self.urdf_loader.path.trim().to_string());
                    }
                    if ui
                        .add_enabled(self.urdf.is_some(), egui::Button::new("Teleop-Man"))
                        .on_hover_text("back to the built-in arm")
                        .clicked()
                    {
                        self.urdf = None;
                        self.model_change = Some(crate::robot::RobotModel::default());
                        self.cam = super::default_camera();
                    }
                });
                if let Some(l) = &self.urdf_loader.loading {
                    ui.label(format!("loading {l} …"));
                }
                if let Some(e) = &self.urdf_loader.error {
                    ui.colored_label(ui.visuals().error_fg_color, e);
                }
                if let Some(u) = &self.urdf {
                    ui.small(format!(
                        "{}: {} links, {} visuals, {} triangles{}",
                        u.arm.chain.name,
                        u.visuals.links.len(),
                        u.visuals.visual_count(),
                        u.triangles(),
                        match u.placeholders() {
                            0 => String::new(),
                            n => format!(", {n} placeholder(s) for missing meshes"),
                        }
                    ));
                }
            });
    }
}
