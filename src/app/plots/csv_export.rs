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
        // UTF-8 bytes, as a Blob stores a string part.
        let downloaded = crate::app::shell::web::download_bytes(
            "iom-plots.csv",
            csv.as_bytes(),
            "text/csv;charset=utf-8",
        );
        self.message = Some(match downloaded {
            Ok(()) => format!("downloaded {rows} rows"),
            Err(e) => format!("download failed: {e}"),
        });
    }
}
