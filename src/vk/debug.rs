//! The validation layer's messenger, whose warnings and errors a context records (the tests
//! fail on any): its callback and create info. (Debug names are `Context::name`.)

use std::ffi::c_void;
use std::sync::{Arc, Mutex};

use ash::vk;

unsafe extern "system" fn debug_callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    // SAFETY: the loader passes a valid callback-data pointer (or null, handled by as_ref) that
    // lives for the duration of the call; its message is a NUL-terminated string.
    let text = unsafe { data.as_ref().and_then(|d| d.message_as_c_str()) }.map_or_else(
        || "(no message)".into(),
        |m| m.to_string_lossy().into_owned(),
    );
    // SAFETY: `user` is `Arc::as_ptr` of the context's message sink, alive while the messenger
    // (and the instance that can call this) exists.
    if let Some(sink) = unsafe { (user as *const Mutex<Vec<String>>).as_ref() } {
        if let Ok(mut v) = sink.lock() {
            v.push(format!("{severity:?}: {text}"));
        }
    }
    vk::FALSE
}

/// The messenger that records validation warnings and errors into `messages` (its user
/// data points into the Arc, which outlives the messenger).
pub(super) fn messenger_info(
    messages: &Arc<Mutex<Vec<String>>>,
) -> vk::DebugUtilsMessengerCreateInfoEXT<'static> {
    vk::DebugUtilsMessengerCreateInfoEXT::default()
        .message_severity(
            vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
                | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
        )
        .message_type(
            vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
        )
        .pfn_user_callback(Some(debug_callback))
        .user_data(Arc::as_ptr(messages) as *mut c_void)
}

