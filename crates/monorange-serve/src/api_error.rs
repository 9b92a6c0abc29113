//! Every error of the API: a status and `{"error": "...", "detail": "..."}`.

use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;

#[derive(Debug, Clone, PartialEq)]
pub struct ApiError {
    pub status: StatusCode,
    /// A short, stable name, such as `not_an_image`.
    pub error: &'static str,
    pub detail: String,
}

impl ApiError {
    pub fn new(status: StatusCode, error: &'static str, detail: impl Into<String>) -> Self {
        ApiError {
            status,
            error,
            detail: detail.into(),
        }
    }

    pub fn bad_request(error: &'static str, detail: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, error, detail)
    }

    /// Busy: try again in a second.
    pub fn busy(detail: impl Into<String>) -> Self {
        Self::new(StatusCode::SERVICE_UNAVAILABLE, "busy", detail)
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = Json(serde_json::json!({"error": self.error, "detail": self.detail}));
        if self.status == StatusCode::SERVICE_UNAVAILABLE {
            (self.status, [(header::RETRY_AFTER, "1")], body).into_response()
        } else {
            (self.status, body).into_response()
        }
    }
}

/// Why a request's body could not be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyFailure {
    /// It did not arrive within the route's deadline.
    TooSlow,
    /// It was longer than the route takes.
    TooLarge,
    /// Cut off, or otherwise unreadable.
    Unreadable,
}

/// The cause of a body read's error, found among its sources.
pub fn body_failure(e: axum::Error) -> BodyFailure {
    let inner = e.into_inner();
    let mut cause: Option<&(dyn std::error::Error + 'static)> = Some(inner.as_ref());
    while let Some(c) = cause {
        if c.is::<tower_http::timeout::TimeoutError>() {
            return BodyFailure::TooSlow;
        }
        if c.is::<http_body_util::LengthLimitError>() {
            return BodyFailure::TooLarge;
        }
        cause = c.source();
    }
    BodyFailure::Unreadable
}
