//! The search page: every asset embedded in the binary (`include_str!`), no CDN.

use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};

const INDEX: &str = include_str!("page/index.html");
const APP_JS: &str = include_str!("page/app.js");
const VIEWER_JS: &str = include_str!("page/viewer.js");
const STYLE: &str = include_str!("page/style.css");

fn asset(body: &'static str, content_type: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, HeaderValue::from_static(content_type)),
            // Everything comes from this server; nothing else may be loaded.
            (
                header::CONTENT_SECURITY_POLICY,
                HeaderValue::from_static(
                    "default-src 'self'; img-src 'self' blob: data:; style-src 'self'; script-src 'self'",
                ),
            ),
            (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
        ],
        body,
    )
        .into_response()
}

pub(crate) async fn index() -> Response {
    asset(INDEX, "text/html; charset=utf-8")
}
pub(crate) async fn app_js() -> Response {
    asset(APP_JS, "text/javascript; charset=utf-8")
}
pub(crate) async fn viewer_js() -> Response {
    asset(VIEWER_JS, "text/javascript; charset=utf-8")
}
pub(crate) async fn style_css() -> Response {
    asset(STYLE, "text/css; charset=utf-8")
}
