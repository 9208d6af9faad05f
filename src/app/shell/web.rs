//! The wasm32 entry point and the few browser calls the app needs (URL query, share
//! link); the page's test hooks are in [`super::test_hooks`].

use eframe::wasm_bindgen::JsCast;

use crate::app::IomApp;

/// The page's document.
pub(super) fn document() -> Option<web_sys::Document> {
    web_sys::window().and_then(|w| w.document())
}

fn set_status(text: &str, is_error: bool) {
    if let Some(el) = document().and_then(|d| d.get_element_by_id("loading_text")) {
        el.set_text_content(Some(text));
        if is_error {
            let _ = el.set_attribute("class", "error");
            if let Some(bar) = document().and_then(|d| d.get_element_by_id("loading_bar")) {
                bar.remove();
            }
        }
    }
}

/// Start the app on the `<canvas id="the_canvas_id">` of index.html. A failure is shown
/// in the page (and the console) instead of a blank canvas.
pub fn start() {
    eframe::WebLogger::init(log::LevelFilter::Warn).ok();
    let web_options = eframe::WebOptions::default();
    wasm_bindgen_futures::spawn_local(async move {
        let Some(canvas) = document()
            .and_then(|d| d.get_element_by_id("the_canvas_id"))
            .and_then(|e| e.dyn_into::<web_sys::HtmlCanvasElement>().ok())
        else {
            set_status(
                "iom-viz: no <canvas id=\"the_canvas_id\"> in the page",
                true,
            );
            return;
        };
        let result = eframe::WebRunner::new()
            .start(
                canvas,
                web_options,
                Box::new(|cc| Ok(Box::new(IomApp::new(cc)))),
            )
            .await;
        match result {
            // The page's indicator stays until the first frames are drawn
            // (`test_hooks::signal_ready` removes it).
            Ok(()) => set_status("Starting iom-viz…", false),
            Err(e) => {
                let msg = format!("iom-viz failed to start: {e:?}");
                log::error!("{msg}");
                set_status(&msg, true);
            }
        }
    });
}

/// The page's query string without `?`, if any.
pub fn query() -> Option<String> {
    let s = web_sys::window()?.location().search().ok()?;
    let s = s.strip_prefix('?').unwrap_or(&s).to_string();
    (!s.is_empty()).then_some(s)
}

/// A full URL of this page with the given query.
pub fn share_url(query: &str) -> String {
    let loc = web_sys::window().map(|w| w.location());
    let base = loc
        .and_then(|l| Some(format!("{}{}", l.origin().ok()?, l.pathname().ok()?)))
        .unwrap_or_default();
    format!("{base}?{query}")
}
