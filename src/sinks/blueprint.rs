//! A Rerun blueprint built from the blueprint archetypes directly, because the SDK's high-level
//! blueprint API has no axis setters: tabs and grids of views, each time-series view with its
//! frequency range (`TimeAxis`), value range (`ScalarAxis`) and legend.

use re_sdk_types::blueprint::archetypes::{
    ContainerBlueprint, PlotLegend, ScalarAxis, TimeAxis, TimePanelBlueprint, ViewBlueprint, ViewContents,
    ViewportBlueprint,
};
use re_sdk_types::blueprint::components::{
    AutoLayout, AutoViews, ContainerKind, Corner2D, GridColumns, IncludedContent, QueryExpression, RootContainer,
    TimelineName, ViewClass,
};
use re_sdk_types::components::Name;
use rerun::external::re_log_types::{BlueprintActivationCommand, LogMsg};
use rerun::RecordingStream;

/// A view of the layout.
#[derive(Clone, Debug)]
pub struct ViewSpec {
    /// `TimeSeries`, `TextDocument`, `TextLog`, `2D`.
    pub class: &'static str,
    pub name: String,
    pub origin: String,
    pub contents: Vec<String>,
    /// Visible range on the x timeline, in its nanosecond units.
    pub x_range_ns: Option<(i64, i64)>,
    pub y_range: Option<[f64; 2]>,
    /// Legend in the bottom-left corner (where falling magnitude and phase curves leave room)
    /// instead of the top right.
    pub legend_bottom_left: bool,
    /// Visible region of a 2D view: `[x0, x1, y0, y1]` in scene units.
    pub bounds_2d: Option<[f64; 4]>,
}

#[derive(Clone, Debug)]
pub enum Node {
    Tabs(String, Vec<Node>),
    Grid(String, Vec<Node>, u32),
    /// Rows with their relative heights.
    Vertical(String, Vec<Node>, Vec<f32>),
    Horizontal(String, Vec<Node>),
    View(ViewSpec),
}

/// A stable id from a path of names (the same layout gets the same ids on every run).
fn id_of(seed: &str) -> [u8; 16] {
    let mut h1: u64 = 0xcbf2_9ce4_8422_2325;
    let mut h2: u64 = 0x9e37_79b9_7f4a_7c15;
    for b in seed.bytes() {
        h1 = (h1 ^ b as u64).wrapping_mul(0x100_0000_01b3);
        h2 = (h2 ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3).rotate_left(5);
    }
    let mut bytes = [0u8; 16];
    bytes[..8].copy_from_slice(&h1.to_be_bytes());
    bytes[8..].copy_from_slice(&h2.to_be_bytes());
    bytes[6] = (bytes[6] & 0x0f) | 0x40; // version 4 layout
    bytes[8] = (bytes[8] & 0x3f) | 0x80;
    bytes
}

fn uuid_text(b: &[u8; 16]) -> String {
    let h: String = b.iter().map(|x| format!("{x:02x}")).collect();
    format!("{}-{}-{}-{}-{}", &h[0..8], &h[8..12], &h[12..16], &h[16..20], &h[20..32])
}

type BpResult = Result<(), rerun::RecordingStreamError>;

fn node_name(node: &Node) -> &str {
    match node {
        Node::Tabs(n, _) | Node::Grid(n, _, _) | Node::Vertical(n, _, _) | Node::Horizontal(n, _) => n,
        Node::View(v) => &v.name,
    }
}

/// Logs `node` and, for a container, its children; returns the blueprint path it was logged at.
fn log_node(
    bp: &RecordingStream,
    node: &Node,
    seed: &str,
    active_tab: Option<&str>,
) -> Result<String, rerun::RecordingStreamError> {
    match node {
        Node::View(v) => log_view(bp, v, seed),
        Node::Tabs(name, children)
        | Node::Grid(name, children, _)
        | Node::Vertical(name, children, _)
        | Node::Horizontal(name, children) => log_container(bp, node, name, children, seed, active_tab),
    }
}

/// One view: its class, contents and, where given, axis ranges, 2-D bounds and legend.
fn log_view(bp: &RecordingStream, v: &ViewSpec, seed: &str) -> Result<String, rerun::RecordingStreamError> {
    let id = id_of(&format!("{seed}/view/{}", v.name));
    let path = format!("view/{}", uuid_text(&id));
    bp.log(
        path.clone(),
        &ViewBlueprint::new(ViewClass(v.class.into()))
            .with_display_name(Name(v.name.clone().into()))
            .with_space_origin(v.origin.clone()),
    )?;
    bp.log(
        format!("{path}/ViewContents"),
        &ViewContents::new(v.contents.iter().map(|q| QueryExpression(q.clone().into()))),
    )?;
    if let Some((a, b)) = v.x_range_ns {
        use re_sdk_types::datatypes::{TimeInt, TimeRange, TimeRangeBoundary};
        let range = re_sdk_types::blueprint::components::TimeRange(TimeRange {
            start: TimeRangeBoundary::Absolute(TimeInt(a)),
            end: TimeRangeBoundary::Absolute(TimeInt(b)),
        });
        bp.log(format!("{path}/TimeAxis"), &TimeAxis::new().with_view_range(range))?;
    }
    if let Some(r) = v.y_range {
        bp.log(format!("{path}/ScalarAxis"), &ScalarAxis::new().with_range(r))?;
    }
    if let Some([x0, x1, y0, y1]) = v.bounds_2d {
        use re_sdk_types::datatypes::{Range1D, Range2D};
        let bounds = re_sdk_types::blueprint::components::VisualBounds2D(Range2D {
            x_range: Range1D([x0, x1]),
            y_range: Range1D([y0, y1]),
        });
        bp.log(format!("{path}/VisualBounds2D"), &re_sdk_types::blueprint::archetypes::VisualBounds2D::new(bounds))?;
    }
    if v.class == "TimeSeries" {
        bp.log(format!("{path}/PlotLegend"), &PlotLegend::new().with_corner(Corner2D::RightTop).with_visible(true))?;
    }
    Ok(path)
}

/// One container, `node` with its `name` and `children`, logged after its children.
fn log_container(
    bp: &RecordingStream,
    node: &Node,
    name: &str,
    children: &[Node],
    seed: &str,
    active_tab: Option<&str>,
) -> Result<String, rerun::RecordingStreamError> {
    let kind = match node {
        Node::Tabs(..) => ContainerKind::Tabs,
        Node::Grid(..) => ContainerKind::Grid,
        Node::Vertical(..) => ContainerKind::Vertical,
        _ => ContainerKind::Horizontal,
    };
    let child_seed = format!("{seed}/{name}");
    let mut paths = Vec::new();
    let mut active = None;
    for c in children {
        let p = log_node(bp, c, &child_seed, active_tab)?;
        if matches!(node, Node::Tabs(..)) && active_tab == Some(node_name(c)) {
            active = Some(p.clone());
        }
        paths.push(IncludedContent(p.into()));
    }
    let id = id_of(&format!("{seed}/container/{name}"));
    let path = format!("container/{}", uuid_text(&id));
    let mut arch = ContainerBlueprint::new(kind).with_display_name(Name(name.to_string().into())).with_contents(paths);
    if let Node::Grid(_, _, cols) = node {
        arch = arch.with_grid_columns(GridColumns((*cols).into()));
    }
    if let Node::Vertical(_, _, shares) = node {
        if shares.len() == children.len() {
            arch =
                arch.with_row_shares(shares.iter().map(|&v| re_sdk_types::blueprint::components::RowShare(v.into())));
        }
    }
    if let Some(p) = active {
        arch = arch.with_active_tab(re_sdk_types::blueprint::components::ActiveTab(p.as_str().into()));
    }
    bp.log(path.clone(), &arch)?;
    Ok(path)
}

/// Sends the layout to `rec` (saved with a recording, or shown at once by a live viewer), with
/// `timeline` selected in the time panel and the tab named `active_tab` in front.
pub fn send(rec: &RecordingStream, root: &Node, timeline: &str, active_tab: Option<&str>) -> BpResult {
    let (bp, storage) = rerun::RecordingStreamBuilder::new("mountfrf").blueprint().memory()?;
    bp.set_time_sequence("blueprint", 0);
    let root_path = log_node(&bp, root, "mountfrf", active_tab)?;
    let root_id = id_of(&format!("mountfrf/container/{}", node_name(root)));
    debug_assert!(root_path.ends_with(&uuid_text(&root_id)));
    bp.log(
        "viewport",
        &ViewportBlueprint::new()
            .with_root_container(RootContainer(re_sdk_types::datatypes::Uuid { bytes: root_id }))
            .with_auto_layout(AutoLayout(false.into()))
            .with_auto_views(AutoViews(false.into())),
    )?;
    bp.log(
        "time_panel",
        &TimePanelBlueprint::new()
            .with_timeline(TimelineName(timeline.into()))
            .with_play_state(re_sdk_types::blueprint::components::PlayState::Paused)
            .with_state(re_sdk_types::blueprint::components::PanelState::Collapsed),
    )?;
    // The plots get the room: the selection panel only shows metadata here.
    use re_sdk_types::blueprint::archetypes::PanelBlueprint;
    use re_sdk_types::blueprint::components::PanelState;
    bp.log("selection_panel", &PanelBlueprint::new().with_state(PanelState::Collapsed))?;
    bp.log("blueprint_panel", &PanelBlueprint::new().with_state(PanelState::Collapsed))?;
    bp.flush_blocking().ok();
    let msgs: Vec<LogMsg> = storage.take();
    let Some(blueprint_id) = msgs.iter().find_map(|m| match m {
        LogMsg::SetStoreInfo(info) => Some(info.info.store_id.clone()),
        _ => None,
    }) else {
        return Ok(());
    };
    rec.send_blueprint(msgs, BlueprintActivationCommand { blueprint_id, make_active: true, make_default: true });
    Ok(())
}
