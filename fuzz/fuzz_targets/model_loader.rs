//! Fuzzes `lti::Model::from_json_str`: any text must load or give an error, never panic; a
//! model that loads must write itself out and load again.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(model) = lti::Model::from_json_str(text) {
        let again = model.to_json_string();
        let reloaded = lti::Model::from_json_str(&again);
        assert!(reloaded.is_ok(), "a model that loaded does not reload: {:?}", reloaded.err());
    }
});
