//! The access token. A program sends `Authorization: Bearer TOKEN`; a browser opens
//! `/?token=TOKEN` once (or types it into the login form) and gets a session cookie
//! that every route accepts, the dashboard's files and streams included, so the
//! token leaves the address bar at once and never rides on a URL again.
//!
//! The session is one random key per server start (32 bytes from the OS), not a
//! table of sessions: nothing to grow, and a restart signs every browser out.

use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{Html, IntoResponse, Response};
use subtle::ConstantTimeEq;

use crate::api_error::ApiError;

pub const COOKIE: &str = "monorange_session";

/// The token and the session key a server checks against.
#[derive(Clone)]
pub struct Auth {
    token: Option<String>,
    session: String,
}

impl Auth {
    /// `None` or an empty token: every request is let through.
    pub fn new(token: Option<String>) -> std::io::Result<Auth> {
        let mut key = [0u8; 32];
        getrandom::fill(&mut key).map_err(|e| std::io::Error::other(format!("no random session key: {e}")))?;
        let session = key.iter().map(|b| format!("{b:02x}")).collect();
        Ok(Auth {
            token: token.filter(|t| !t.is_empty()),
            session,
        })
    }

    pub fn required(&self) -> bool {
        self.token.is_some()
    }

    fn is_token(&self, given: &str) -> bool {
        self.token
            .as_deref()
            .is_some_and(|t| bool::from(t.as_bytes().ct_eq(given.as_bytes())))
    }

    fn is_session(&self, given: &str) -> bool {
        bool::from(self.session.as_bytes().ct_eq(given.as_bytes()))
    }

    /// Whether a request's headers alone prove the token, as a program's
    /// `Authorization: Bearer` or a signed-in browser's session cookie: the rule
    /// for connections that are not routes of the API (the Foxglove WebSocket).
    pub fn admits(&self, headers: &HeaderMap) -> bool {
        !self.required()
            || bearer(headers).is_some_and(|t| self.is_token(t))
            || session_cookie(headers).any(|c| self.is_session(c))
    }

    /// The `Set-Cookie` value that signs a browser in.
    fn cookie(&self) -> String {
        format!("{COOKIE}={}; HttpOnly; SameSite=Strict; Path=/", self.session)
    }
}

/// `Authorization: Bearer X`, the scheme in any case (RFC 9110: schemes are
/// case-insensitive).
fn bearer(headers: &HeaderMap) -> Option<&str> {
    let value = headers.get(header::AUTHORIZATION)?.to_str().ok()?;
    let (scheme, rest) = value.split_once(' ')?;
    scheme.eq_ignore_ascii_case("bearer").then(|| rest.trim())
}

fn session_cookie(headers: &HeaderMap) -> impl Iterator<Item = &str> {
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|kv| kv.trim().strip_prefix(COOKIE)?.strip_prefix('='))
}

/// `token=` of a query, percent-decoded.
pub fn query_token(query: Option<&str>) -> Option<String> {
    form_urlencoded::parse(query?.as_bytes())
        .find(|(k, _)| k == "token")
        .map(|(_, v)| v.into_owned())
}

/// What a request proves.
enum Presented {
    Nothing,
    Session,
    /// The token itself, in the query of a page a browser opened.
    QueryToken,
    Bearer,
    Wrong,
}

fn presented(auth: &Auth, req: &Request) -> Presented {
    if let Some(given) = bearer(req.headers()) {
        return if auth.is_token(given) {
            Presented::Bearer
        } else {
            Presented::Wrong
        };
    }
    if session_cookie(req.headers()).any(|c| auth.is_session(c)) {
        return Presented::Session;
    }
    match query_token(req.uri().query()) {
        Some(given) if auth.is_token(&given) => Presented::QueryToken,
        Some(_) => Presented::Wrong,
        None => Presented::Nothing,
    }
}

/// Lets a request through when no token is set, or when it proves it has it. A
/// page opened with the token in its query is sent on to the same path without
/// it, signed in by the cookie.
pub async fn require_token(State(auth): State<Auth>, req: Request, next: Next) -> Response {
    if !auth.required() {
        return next.run(req).await;
    }
    match presented(&auth, &req) {
        Presented::Bearer | Presented::Session => next.run(req).await,
        Presented::QueryToken if req.method() == Method::GET => {
            let location = req.uri().path().to_string();
            (
                StatusCode::SEE_OTHER,
                [
                    (header::SET_COOKIE, auth.cookie()),
                    (header::LOCATION, location),
                    (header::CACHE_CONTROL, "no-store".to_string()),
                ],
            )
                .into_response()
        }
        // A program that cannot send headers may still give the token in the query.
        Presented::QueryToken => next.run(req).await,
        Presented::Nothing if wants_page(&req) => login_page(StatusCode::UNAUTHORIZED),
        Presented::Nothing | Presented::Wrong => ApiError::new(
            StatusCode::UNAUTHORIZED,
            "unauthorized",
            "send the server's token as 'Authorization: Bearer TOKEN', or open /?token=TOKEN in a browser",
        )
        .into_response(),
    }
}

/// A browser asking for the dashboard gets the login form rather than JSON.
fn wants_page(req: &Request) -> bool {
    req.method() == Method::GET && req.uri().path() == "/"
}

fn login_page(status: StatusCode) -> Response {
    (status, Html(include_str!("../static/login.html"))).into_response()
}

/// `POST /login` with the form's `token` field: the cookie and the dashboard, or the
/// form again.
pub async fn login(State(auth): State<Auth>, body: axum::body::Bytes) -> Response {
    let given = form_urlencoded::parse(&body)
        .find(|(k, _)| k == "token")
        .map(|(_, v)| v.into_owned());
    match given {
        Some(t) if !auth.required() || auth.is_token(&t) => (
            StatusCode::SEE_OTHER,
            [(header::SET_COOKIE, auth.cookie()), (header::LOCATION, "/".to_string())],
        )
            .into_response(),
        _ => login_page(StatusCode::UNAUTHORIZED),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn headers(pairs: &[(header::HeaderName, &str)]) -> HeaderMap {
        let mut h = HeaderMap::new();
        for (k, v) in pairs {
            h.append(k, v.parse().unwrap());
        }
        h
    }

    #[test]
    fn the_bearer_scheme_is_case_insensitive() {
        for value in ["Bearer s", "bearer s", "BEARER s"] {
            assert_eq!(bearer(&headers(&[(header::AUTHORIZATION, value)])), Some("s"));
        }
        assert_eq!(bearer(&headers(&[(header::AUTHORIZATION, "Basic s")])), None);
    }

    #[test]
    fn query_tokens_are_percent_decoded() {
        assert_eq!(query_token(Some("a=1&token=a%2Bb%2F%3D")).as_deref(), Some("a+b/="));
        assert_eq!(query_token(Some("a=1")), None);
        assert_eq!(query_token(None), None);
    }

    #[test]
    fn the_session_cookie_is_found_among_others() {
        let h = headers(&[(header::COOKIE, "x=1; monorange_session=abc; y=2")]);
        assert_eq!(session_cookie(&h).collect::<Vec<_>>(), ["abc"]);
    }

    #[test]
    fn headers_admit_with_the_token_or_the_session_only() {
        let auth = Auth::new(Some("s3cret".into())).unwrap();
        let cookie = format!("{COOKIE}={}", auth.session);
        assert!(auth.admits(&headers(&[(header::AUTHORIZATION, "Bearer s3cret")])));
        assert!(auth.admits(&headers(&[(header::COOKIE, &cookie)])));
        assert!(!auth.admits(&headers(&[(header::AUTHORIZATION, "Bearer s3cre")])));
        assert!(!auth.admits(&headers(&[(header::COOKIE, "monorange_session=s3cret")])));
        assert!(!auth.admits(&HeaderMap::new()));
        assert!(Auth::new(None).unwrap().admits(&HeaderMap::new()), "no token, no check");
    }

    #[test]
    fn tokens_and_sessions_match_only_exactly() {
        let auth = Auth::new(Some("s3cret".into())).unwrap();
        assert!(auth.is_token("s3cret"));
        assert!(!auth.is_token("s3cre") && !auth.is_token("s3cret2") && !auth.is_token(""));
        assert!(auth.is_session(&auth.session.clone()));
        assert!(!auth.is_session("s3cret"));
        assert_eq!(auth.session.len(), 64);
        assert_ne!(auth.session, Auth::new(None).unwrap().session, "a fresh key each start");
    }
}
