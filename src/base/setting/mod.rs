//! How a setting is declared: once, in one table row, from which everything else is made.
//!
//! A settings struct is written with [`settings_struct!`]: each field with its type, default,
//! and — when it is a settings key — the key, its help text and its range check. From that one
//! row come the struct field, its default, the key's parser and formatter (`--set`, settings
//! files, the command lines the inspector copies), its typed clap flag (`neelab render
//! --KEY`), its range check in `validate`, and its row of docs/settings.md. An enum whose value
//! the shaders read is written with [`setting_enum!`]: each variant with its name and, for the
//! shaders, its GLSL constant and value — from which come the enum, `name()`, `gpu_value()`,
//! clap's `ValueEnum`, serde and the GLSL `#define`s.
//!
//! Adding a numeric setting is one row of the table (`RenderSettings`, src/render/settings.rs)
//! plus its use. One the shaders read is marked `shader FIELD` in its row, which packs it into
//! the frame parameters' field of that name (`SettingsTable::shader_values`, written by
//! `gpu_types::write_shader_values`): its row, its `GpuFrameParams` field and the GLSL that
//! reads it are the three places.

pub mod switches;

/// A value a settings key takes: parsed from and formatted to the text of `--set`, settings
/// files and command lines.
pub trait SettingValue: Sized + Clone + Send + Sync + 'static {
    /// Parses `text` for `key` (the key goes into the error).
    fn parse_setting(key: &str, text: &str) -> Result<Self, String>;
    /// The text that parses back to `self` (floats in their shortest exact form).
    fn format_setting(&self) -> String;
    /// `self` as a TOML value (strings quoted).
    fn toml_setting(&self) -> String {
        self.format_setting()
    }
    /// What the key takes, for help texts and docs/settings.md.
    fn value_hint() -> String;
    /// The flag's value placeholder in `--help`.
    fn value_placeholder() -> String {
        "N".into()
    }
    /// A switch: a clap flag without a value, present = true.
    const IS_SWITCH: bool = false;
}

impl SettingValue for u32 {
    fn parse_setting(key: &str, text: &str) -> Result<Self, String> {
        text.trim().parse().map_err(|_| format!("{key}: '{text}' is not a non-negative integer"))
    }
    fn format_setting(&self) -> String {
        self.to_string()
    }
    fn value_hint() -> String {
        "integer".into()
    }
}

impl SettingValue for f32 {
    fn parse_setting(key: &str, text: &str) -> Result<Self, String> {
        let v: f32 = text.trim().parse().map_err(|_| format!("{key}: '{text}' is not a number"))?;
        if !v.is_finite() {
            return Err(format!("{key}: {text} is not finite"));
        }
        Ok(v)
    }
    fn format_setting(&self) -> String {
        format!("{self:?}")
    }
    fn value_hint() -> String {
        "number".into()
    }
    fn value_placeholder() -> String {
        "X".into()
    }
}

impl SettingValue for bool {
    fn parse_setting(key: &str, text: &str) -> Result<Self, String> {
        match text.trim() {
            "true" => Ok(true),
            "false" => Ok(false),
            _ => Err(format!("{key}: '{text}' is not true or false")),
        }
    }
    fn format_setting(&self) -> String {
        self.to_string()
    }
    fn value_hint() -> String {
        "`true`, `false`".into()
    }
    const IS_SWITCH: bool = true;
}

/// A number a setting can leave to the renderer: `auto` (`None`) or the number.
pub trait AutoNumber: SettingValue + Copy {}
impl AutoNumber for u32 {}
impl AutoNumber for f32 {}

/// A number or `auto` (`None`): a value the renderer derives when not given.
impl<T: AutoNumber> SettingValue for Option<T> {
    fn parse_setting(key: &str, text: &str) -> Result<Self, String> {
        match text.trim() {
            "auto" => Ok(None),
            t => T::parse_setting(key, t).map(Some),
        }
    }
    fn format_setting(&self) -> String {
        self.map_or("auto".to_string(), |v| v.format_setting())
    }
    fn toml_setting(&self) -> String {
        self.map_or("\"auto\"".to_string(), |v| v.format_setting())
    }
    fn value_hint() -> String {
        format!("{}, or `auto`", T::value_hint())
    }
    fn value_placeholder() -> String {
        format!("{}|auto", T::value_placeholder())
    }
}

/// A point or direction `x,y,z` (brackets allowed), or `auto` (`None`: the scene's).
impl SettingValue for Option<glam::Vec3> {
    fn parse_setting(key: &str, text: &str) -> Result<Self, String> {
        if text.trim() == "auto" {
            return Ok(None);
        }
        let parts: Vec<&str> = text.trim().trim_matches(|c| c == '[' || c == ']').split(',').collect();
        if parts.len() != 3 {
            return Err(format!("{key}: '{text}' is not three numbers x,y,z"));
        }
        let n = |i: usize| f32::parse_setting(key, parts[i]);
        Ok(Some(glam::Vec3::new(n(0)?, n(1)?, n(2)?)))
    }
    fn format_setting(&self) -> String {
        self.map_or("auto".to_string(), |v| format!("{:?},{:?},{:?}", v.x, v.y, v.z))
    }
    fn toml_setting(&self) -> String {
        self.map_or("\"auto\"".to_string(), |v| format!("[{:?}, {:?}, {:?}]", v.x, v.y, v.z))
    }
    fn value_hint() -> String {
        "`x,y,z`".into()
    }
    fn value_placeholder() -> String {
        "X,Y,Z".into()
    }
}

/// A setting's value as the shaders read it: a GLSL `uint` or `float`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ShaderValue {
    Uint(u32),
    Float(f32),
}

/// A setting type the shaders can read (rows marked `shader FIELD`).
pub trait ShaderSetting {
    fn shader_value(&self) -> ShaderValue;
}

impl ShaderSetting for u32 {
    fn shader_value(&self) -> ShaderValue {
        ShaderValue::Uint(*self)
    }
}

impl ShaderSetting for f32 {
    fn shader_value(&self) -> ShaderValue {
        ShaderValue::Float(*self)
    }
}

/// GLSL has no bool in a buffer: 0 or 1.
impl ShaderSetting for bool {
    fn shader_value(&self) -> ShaderValue {
        ShaderValue::Uint(*self as u32)
    }
}

/// One key of a settings struct: what docs, help texts and clap are made from.
#[derive(Debug, Clone)]
pub struct KeyInfo {
    /// The key (`_` between words; `-` is accepted too).
    pub key: &'static str,
    /// Older names the key is still read under (never written).
    pub aliases: &'static [&'static str],
    /// What it takes (`integer`, `number`, `` `a`, `b` ``…).
    pub value: String,
    /// One line of help.
    pub help: &'static str,
    /// The built-in default, formatted.
    pub default: String,
}

/// A settings struct made by [`settings_struct!`].
pub trait SettingsTable {
    /// Applies `key = text`. `Ok(false)`: not a key of this struct.
    fn apply_key(&mut self, key: &str, text: &str) -> Result<bool, String>;
    /// Every key with its value, in declaration order.
    fn assignments(&self, out: &mut Vec<(&'static str, String)>);
    /// Every key with its value as TOML, in declaration order.
    fn toml_assignments(&self, out: &mut Vec<(&'static str, String)>);
    /// Every key's description, in declaration order.
    fn key_infos(out: &mut Vec<KeyInfo>);
    /// The range checks of the keys: the first that fails, naming its key.
    fn check_ranges(&self) -> Result<(), String>;
    /// The clap flags of the keys (`--KEY`, typed: each parses into the key's type).
    fn clap_args(out: &mut Vec<clap::Arg>);
    /// Applies the flags given on the command line (and only those).
    fn apply_matches(&mut self, matches: &clap::ArgMatches);
    /// The values of the keys the shaders read (rows marked `shader FIELD`), each with the
    /// name of the frame-parameter field it goes into, in declaration order.
    fn shader_values(&self, out: &mut Vec<(&'static str, ShaderValue)>);
}

/// The clap flag of one key: `--key-with-dashes`, typed by its [`SettingValue`].
pub fn clap_arg<T: SettingValue>(
    key: &'static str,
    aliases: &'static [&'static str],
    help: &'static str,
    default: &T,
) -> clap::Arg {
    let mut chars = help.chars();
    let capitalised: String = chars.next().map(|c| c.to_uppercase().chain(chars).collect()).unwrap_or_default();
    let help =
        if T::IS_SWITCH { capitalised } else { format!("{capitalised} [default: {}]", default.format_setting()) };
    let mut arg = clap::Arg::new(key).long(key.replace('_', "-")).help(help);
    for alias in aliases {
        arg = arg.alias(alias.replace('_', "-"));
    }
    if T::IS_SWITCH {
        arg.action(clap::ArgAction::SetTrue)
    } else {
        arg.action(clap::ArgAction::Set)
            .value_name(T::value_placeholder())
            .allow_hyphen_values(true)
            .value_parser(move |text: &str| T::parse_setting(key, text))
    }
}

/// The value of `key`'s flag when the command line gave it.
pub fn given<T: SettingValue>(matches: &clap::ArgMatches, key: &str) -> Option<T> {
    if matches.value_source(key) != Some(clap::parser::ValueSource::CommandLine) {
        return None;
    }
    matches.get_one::<T>(key).cloned()
}

/// Declares a settings struct: each field once, with its default and — for a settings key —
/// `=> key "name" [alias "old"], [shader FIELD,] help "…" [, check |v| condition, "must be …"]`.
/// `shader FIELD`: the shaders read the value, from the frame parameters' field FIELD
/// ([`SettingsTable::shader_values`]; the type must be a [`ShaderSetting`]). A field marked
/// `=> nested keys` is a struct of its own [`SettingsTable`] whose keys count as this one's.
///
/// ```ignore
/// settings_struct! {
///     /// Doc of the struct.
///     #[derive(Debug, Clone, PartialEq, serde::Serialize)]
///     pub struct Example {
///         /// Doc of the field.
///         pub spp: u32 = 64 => key "spp", help "samples per pixel", check |v| *v >= 1, "must be at least 1";
///         pub bounces: u32 = 8 => key "bounces", shader max_bounces, help "scattering events per path";
///         pub inner: Inner = Inner::default() => nested keys;
///         pub not_a_key: u32 = 0;
///     }
/// }
/// ```
#[macro_export]
macro_rules! settings_struct {
    (
        $(#[$struct_meta:meta])*
        pub struct $name:ident {
            $(
                $(#[$field_meta:meta])*
                pub $field:ident : $ty:ty = $default:expr
                $( => key $key:literal $(alias $alias:literal)?, $(shader $shader:ident,)? help $help:literal
                    $(, check $check:expr, $message:literal)? )?
                $( => nested $nested:ident )?
                ;
            )*
        }
    ) => {
        $(#[$struct_meta])*
        pub struct $name {
            $( $(#[$field_meta])* pub $field: $ty, )*
        }

        impl Default for $name {
            fn default() -> Self {
                $name { $( $field: $default, )* }
            }
        }

        impl $crate::setting::SettingsTable for $name {
            fn apply_key(&mut self, key: &str, text: &str) -> Result<bool, String> {
                $( $(
                    if key == $key $(|| key == $alias)? {
                        self.$field = <$ty as $crate::setting::SettingValue>::parse_setting(key, text)?;
                        return Ok(true);
                    }
                )? )*
                $( $(
                    $crate::settings_struct!(@nested $nested);
                    if $crate::setting::SettingsTable::apply_key(&mut self.$field, key, text)? {
                        return Ok(true);
                    }
                )? )*
                Ok(false)
            }

            fn assignments(&self, out: &mut Vec<(&'static str, String)>) {
                $(
                    $( out.push(($key, $crate::setting::SettingValue::format_setting(&self.$field))); )?
                    $( $crate::settings_struct!(@nested $nested);
                       $crate::setting::SettingsTable::assignments(&self.$field, out); )?
                )*
            }

            fn toml_assignments(&self, out: &mut Vec<(&'static str, String)>) {
                $(
                    $( out.push(($key, $crate::setting::SettingValue::toml_setting(&self.$field))); )?
                    $( $crate::settings_struct!(@nested $nested);
                       $crate::setting::SettingsTable::toml_assignments(&self.$field, out); )?
                )*
            }

            fn key_infos(out: &mut Vec<$crate::setting::KeyInfo>) {
                let defaults = <$name as Default>::default();
                $(
                    $( out.push($crate::setting::KeyInfo {
                        key: $key,
                        aliases: &[$($alias)?],
                        value: <$ty as $crate::setting::SettingValue>::value_hint(),
                        help: $help,
                        default: $crate::setting::SettingValue::format_setting(&defaults.$field),
                    }); )?
                    $( $crate::settings_struct!(@nested $nested);
                       <$ty as $crate::setting::SettingsTable>::key_infos(out); )?
                )*
                let _ = defaults;
            }

            fn check_ranges(&self) -> Result<(), String> {
                $( $( $(
                    let check: fn(&$ty) -> bool = $check;
                    if !check(&self.$field) {
                        return Err(format!(
                            "{} {}, got {}",
                            $key,
                            $message,
                            $crate::setting::SettingValue::format_setting(&self.$field)
                        ));
                    }
                )? )? )*
                $( $( $crate::settings_struct!(@nested $nested);
                      $crate::setting::SettingsTable::check_ranges(&self.$field)?; )? )*
                Ok(())
            }

            fn clap_args(out: &mut Vec<clap::Arg>) {
                let defaults = <$name as Default>::default();
                $(
                    $( out.push($crate::setting::clap_arg::<$ty>($key, &[$($alias)?], $help, &defaults.$field)); )?
                    $( $crate::settings_struct!(@nested $nested);
                       <$ty as $crate::setting::SettingsTable>::clap_args(out); )?
                )*
                let _ = defaults;
            }

            fn apply_matches(&mut self, matches: &clap::ArgMatches) {
                $(
                    $( if let Some(v) = $crate::setting::given::<$ty>(matches, $key) {
                        self.$field = v;
                    } )?
                    $( $crate::settings_struct!(@nested $nested);
                       $crate::setting::SettingsTable::apply_matches(&mut self.$field, matches); )?
                )*
            }

            fn shader_values(&self, out: &mut Vec<(&'static str, $crate::setting::ShaderValue)>) {
                $(
                    $( $(
                        out.push((stringify!($shader), $crate::setting::ShaderSetting::shader_value(&self.$field)));
                    )? )?
                    $( $crate::settings_struct!(@nested $nested);
                       $crate::setting::SettingsTable::shader_values(&self.$field, out); )?
                )*
                let _ = out;
            }
        }
    };
    // `=> nested keys`: the field's own keys count as this struct's.
    (@nested keys) => {};
}

/// Declares a settings enum: each variant once, with its name and, when the shaders read the
/// value, its GLSL constant and value.
///
/// ```ignore
/// setting_enum! {
///     /// Doc of the enum.
///     pub enum MisHeuristic {
///         /// Doc of the variant.
///         Power = "power" => "MIS_HEURISTIC_POWER" 0,
///         Balance = "balance" => "MIS_HEURISTIC_BALANCE" 1,
///     }
/// }
/// ```
/// Without GLSL values (`Power = "power",`) the enum has no `gpu_value`.
#[macro_export]
macro_rules! setting_enum {
    (
        $(#[$enum_meta:meta])*
        pub enum $name:ident {
            $( $(#[$variant_meta:meta])* $variant:ident = $text:literal => $glsl:literal $value:literal, )+
        }
    ) => {
        $crate::setting_enum!(@common $(#[$enum_meta])* $name { $( $(#[$variant_meta])* $variant = $text, )+ });

        impl $name {
            /// The value the shaders read (one of [`Self::GLSL_CONSTANTS`]).
            pub fn gpu_value(self) -> u32 {
                match self {
                    $( $name::$variant => $value, )+
                }
            }
            /// The GLSL `#define`s of the values.
            pub const GLSL_CONSTANTS: &'static [(&'static str, u32)] = &[ $( ($glsl, $value), )+ ];
        }

        impl $crate::setting::ShaderSetting for $name {
            fn shader_value(&self) -> $crate::setting::ShaderValue {
                $crate::setting::ShaderValue::Uint(self.gpu_value())
            }
        }
    };
    (
        $(#[$enum_meta:meta])*
        pub enum $name:ident {
            $( $(#[$variant_meta:meta])* $variant:ident = $text:literal, )+
        }
    ) => {
        $crate::setting_enum!(@common $(#[$enum_meta])* $name { $( $(#[$variant_meta])* $variant = $text, )+ });
    };
    (@common $(#[$enum_meta:meta])* $name:ident { $( $(#[$variant_meta:meta])* $variant:ident = $text:literal, )+ }) => {
        $(#[$enum_meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name {
            $( $(#[$variant_meta])* $variant, )+
        }

        impl $name {
            /// Every value, in declaration order.
            pub const ALL: [$name; [$( $text ),+].len()] = [ $( $name::$variant, )+ ];

            /// The name the command line, settings files and reports use.
            pub fn name(self) -> &'static str {
                match self {
                    $( $name::$variant => $text, )+
                }
            }

            /// The value named `text` (ASCII case ignored).
            pub fn from_name(text: &str) -> Option<$name> {
                Self::ALL.iter().copied().find(|v| v.name().eq_ignore_ascii_case(text.trim()))
            }
        }

        impl clap::ValueEnum for $name {
            fn value_variants<'a>() -> &'a [Self] {
                &Self::ALL
            }
            fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
                Some(clap::builder::PossibleValue::new(self.name()))
            }
        }

        impl serde::Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.name())
            }
        }

        impl $crate::setting::SettingValue for $name {
            fn parse_setting(key: &str, text: &str) -> Result<Self, String> {
                $name::from_name(text).ok_or_else(|| {
                    let names: Vec<&str> = Self::ALL.iter().map(|v| v.name()).collect();
                    format!("{key}: '{text}' is not one of {}", names.join(", "))
                })
            }
            fn format_setting(&self) -> String {
                self.name().to_string()
            }
            fn toml_setting(&self) -> String {
                format!("\"{}\"", self.name())
            }
            fn value_hint() -> String {
                let names: Vec<String> = Self::ALL.iter().map(|v| format!("`{}`", v.name())).collect();
                names.join(", ")
            }
            fn value_placeholder() -> String {
                let names: Vec<&str> = Self::ALL.iter().map(|v| v.name()).collect();
                names.join("|")
            }
        }
    };
}
