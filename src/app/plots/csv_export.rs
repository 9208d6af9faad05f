//! The plots' CSV export: the visible window written to a file (native) or offered as a
//! download (wasm32), and copied to the clipboard either way.

use eframe::egui;

use super::PlotsPanel;
use crate::session::history::History;

impl PlotsPanel {
    /// Write the visible window to [`PlotsPanel::csv_path`] and copy it to the clipboard.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn export_native(&mut self, ctx: &egui::Context, history: &History) {
        let csv = self.visible_csv(history);
        let rows = csv.lines().count().saturating_sub(1);
        ctx.copy_text(csv.clone());
        self.message = Some(match std::fs::write(&self.csv_path, &csv) {
            Ok(()) => format!("wrote {rows} rows to {} (also copied)", self.csv_path),
            Err(e) => format!("could not write {}: {e} (copied instead)", self.csv_path),
        });
    }

    /// Offer the visible window as `iom-plots.csv` and copy it to the clipboard.
    #[cfg(target_arch = "wasm32")]
    pub(super) fn export_download(&mut self, ctx: &egui::Context, history: &History) {
        let csv = self.visible_csv(history);
        let rows = csv.lines().count().saturating_sub(1);
        ctx.copy_text(csv.clone());
        self.message = Some(match download_csv("iom-plots.csv", &csv) {
            Ok(()) => format!("downloaded {rows} rows"),
            Err(e) => format!("download failed: {e}"),
        });
    }
}

/// Offer `text` as a file download (Blob + a temporary `<a download>`).
#[cfg(target_arch = "wasm32")]
fn download_csv(file_name: &str, text: &str) -> Result<(), String> {
    use eframe::wasm_bindgen::{JsCast, JsValue};
    use web_sys::js_sys;
    let err = |e: JsValue| format!("{e:?}");
    let parts = js_sys::Array::new();
    parts.push(&JsValue::from_str(text));
    let opts = web_sys::BlobPropertyBag::new();
    opts.set_type("text/csv;charset=utf-8");
    let blob = web_sys::Blob::new_with_str_sequence_and_options(&parts, &opts).map_err(err)?;
    let url = web_sys::Url::create_object_url_with_blob(&blob).map_err(err)?;
    let document = web_sys::window()
        .and_then(|w| w.document())
        .ok_or("no document")?;
    let a: web_sys::HtmlAnchorElement = document
        .create_element("a")
        .map_err(err)?
        .dyn_into()
        .map_err(|_| "not an anchor".to_string())?;
    a.set_href(&url);
    a.set_download(file_name);
    a.click();
    web_sys::Url::revoke_object_url(&url).map_err(err)?;
    Ok(())
}
