// photonbake web viewer: shows a baked .glb whose materials carry MOZ_lightmap.
//
// URL parameters
//   model=path/to/file.glb    model to load, relative to this page (default ../out/scene.glb)
//   tonemap=aces|agx|neutral|none   tone mapping for the canvas (default aces)
//   exposure=1.0              tone mapping exposure
//   linear=1                  canvas shows linear values: LinearSRGBColorSpace output,
//                             no tone mapping, pixel ratio 1, no MSAA (used by tests)
//   shading=lambert|standard  material used for lightmapped surfaces (see moz_lightmap.js)
//   materials=1               list every MOZ_lightmap material in the overlay (default: a summary)
//   camera=x,y,z&target=x,y,z initial camera (default: framed from +z; a closed room
//                             seen from outside is entered through its front wall)
//   fov=50                    vertical field of view in degrees (default 50; 70 when the
//                             default framing enters a room)
//
// No lights and no environment: the lightmaps carry all the light.
//
// window.viewer = {
//   ready: Promise<info>             resolves once the model is loaded and drawn
//   info                             what was loaded (MOZ_lightmap materials etc.)
//   probe(x, y, z, {source})         projects world point (x, y, z) with the camera and
//                                    returns the colour rendered at that pixel:
//                                    source 'target' (default) renders into a float render
//                                    target, i.e. exact linear, un-tone-mapped values;
//                                    source 'canvas' reads the canvas (8 bit, output
//                                    colour space and tone mapping applied).
//   setCamera(pos, target, up?)      moves the camera ([x, y, z] arrays), re-renders
//   render()
// }

import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { MozLightmapExtension, MOZ_LIGHTMAP } from './moz_lightmap.js';

const params = new URLSearchParams( location.search );
const modelUrl = params.get( 'model' ) || '../out/scene.glb';
const linear = params.get( 'linear' ) === '1';
const shading = params.get( 'shading' ) === 'standard' ? 'standard' : 'lambert';
const TONEMAPS = {
	aces: THREE.ACESFilmicToneMapping,
	agx: THREE.AgXToneMapping,
	neutral: THREE.NeutralToneMapping,
	none: THREE.NoToneMapping,
};
const tonemapName = linear ? 'none' : ( params.get( 'tonemap' ) || 'aces' );
if ( ! ( tonemapName in TONEMAPS ) ) console.warn( `unknown tonemap=${ tonemapName }; using aces` );

const hud = document.getElementById( 'hud' );

// ---------------------------------------------------------------- renderer
const renderer = new THREE.WebGLRenderer( { antialias: ! linear, preserveDrawingBuffer: true } );
renderer.setPixelRatio( linear ? 1 : window.devicePixelRatio );
renderer.setSize( window.innerWidth, window.innerHeight );
renderer.outputColorSpace = linear ? THREE.LinearSRGBColorSpace : THREE.SRGBColorSpace;
renderer.toneMapping = TONEMAPS[ tonemapName ] ?? THREE.ACESFilmicToneMapping;
renderer.toneMappingExposure = parseFloat( params.get( 'exposure' ) || '1' );
document.body.appendChild( renderer.domElement );

const scene = new THREE.Scene();
scene.background = new THREE.Color( 0x333333 );

const fovParam = Number( params.get( 'fov' ) );
const userFov = fovParam > 0 && fovParam < 180 ? fovParam : null;
const camera = new THREE.PerspectiveCamera( userFov ?? 50, window.innerWidth / window.innerHeight, 0.01, 1000 );
camera.position.set( 0, 1, 4 );

const controls = new OrbitControls( camera, renderer.domElement );
controls.addEventListener( 'change', render );

function render() {

	renderer.render( scene, camera );

}

window.addEventListener( 'resize', () => {

	camera.aspect = window.innerWidth / window.innerHeight;
	camera.updateProjectionMatrix();
	renderer.setSize( window.innerWidth, window.innerHeight );
	render();

} );

// ---------------------------------------------------------------- loading
const info = { model: modelUrl, shading, tonemap: tonemapName, linear, lightmapped: 0, materials: 0, lightmaps: [], lightsRemoved: 0 };

function parseVec( name ) {

	const v = ( params.get( name ) || '' ).split( ',' ).map( Number );
	return v.length === 3 && v.every( Number.isFinite ) ? v : null;

}

function frame( object ) {

	const box = new THREE.Box3().setFromObject( object );
	if ( box.isEmpty() ) return;
	const centre = box.getCenter( new THREE.Vector3() );
	const size = box.getSize( new THREE.Vector3() ).length();
	camera.near = size / 1000;
	camera.far = size * 20;
	camera.updateProjectionMatrix();
	const userPos = parseVec( 'camera' );
	if ( userPos ) {

		setCamera( userPos, parseVec( 'target' ) ?? centre.toArray() );
		return;

	}
	// look from +z (glTF's front), far enough to see the whole bounding box
	const dist = 1.1 * size / ( 2 * Math.tan( THREE.MathUtils.degToRad( camera.fov / 2 ) ) );
	// If the first surface straight in front of the centre faces away from us,
	// we are outside a closed room (a Cornell box): stand just inside that wall.
	const front = centre.clone().add( new THREE.Vector3( 0, 0, dist ) );
	const hit = new THREE.Raycaster( front, new THREE.Vector3( 0, 0, - 1 ) ).intersectObject( object, true )[ 0 ];
	let pos = centre.clone().add( new THREE.Vector3( 0.2, 0.15, 0.97 ).multiplyScalar( dist ) );
	if ( hit && hit.face && hit.face.normal.clone().transformDirection( hit.object.matrixWorld ).z < 0 ) {

		pos = hit.point.clone().add( new THREE.Vector3( 0, 0, - 0.01 * size ) );
		camera.fov = userFov ?? 70; // a room seen from its wall needs a wider view
		camera.updateProjectionMatrix();

	}
	setCamera( pos.toArray(), centre.toArray() );

}

function setCamera( pos, target, up = [ 0, 1, 0 ] ) {

	camera.up.fromArray( up );
	camera.position.fromArray( pos );
	controls.target.fromArray( target );
	camera.lookAt( controls.target );
	controls.update();
	render();

}

function showHud() {

	// One summary line; the per-material list only with ?materials=1 (a level has hundreds).
	const textures = new Set( info.lightmaps.map( ( l ) => l.index ) );
	const intensities = info.lightmaps.map( ( l ) => l.intensity );
	const range = intensities.length ? ` intensity ${ Math.min( ...intensities ).toPrecision( 3 ) }–${ Math.max( ...intensities ).toPrecision( 3 ) }` : '';
	const lines = [
		`${ modelUrl }`,
		`MOZ_lightmap: ${ info.lightmapped } of ${ info.materials } materials` + ( info.lightmapped ? ` (${ shading }), ${ textures.size } lightmap texture(s),${ range }` : '' ),
		...( params.get( 'materials' ) === '1' ? info.lightmaps.map( ( l ) => `  ${ l.name ?? 'material ' + l.material }: texture ${ l.index }, TEXCOORD_${ l.texCoord }, intensity ${ l.intensity }` ) : [] ),
		...( info.lightsRemoved ? [ `${ info.lightsRemoved } punctual light(s) in the file left out: the lightmaps carry their light` ] : [] ),
		`output: ${ linear ? 'linear (test mode)' : 'sRGB' }, tone mapping ${ tonemapName }`,
	];
	hud.textContent = lines.join( '\n' );

}

const loader = new GLTFLoader();
loader.register( ( parser ) => new MozLightmapExtension( parser, { shading } ) );

const ready = loader.loadAsync( modelUrl ).then( ( gltf ) => {

	const root = gltf.scene;
	// remember the glTF node names (three.js sanitizes object names)
	root.traverse( ( o ) => {

		const ref = gltf.parser.associations.get( o );
		if ( ref && ref.nodes !== undefined ) o.userData.gltfNode = gltf.parser.json.nodes[ ref.nodes ].name ?? `node_${ ref.nodes }`;

	} );
	const ml = gltf.userData[ MOZ_LIGHTMAP ];
	info.materials = ml.total;
	info.lightmapped = ml.count;
	info.lightmaps = ml.materials;
	// Baked light is in the lightmaps: a punctual light kept in the file (KHR_lights_punctual)
	// would light the lightmapped materials a second time.
	if ( ml.count > 0 ) {

		const lights = [];
		root.traverse( ( o ) => {

			if ( o.isLight ) lights.push( o );

		} );
		lights.forEach( ( l ) => l.removeFromParent() );
		info.lightsRemoved = lights.length;

	}
	scene.add( root );
	showHud();
	frame( root );
	return info;

} ).catch( ( err ) => {

	hud.classList.add( 'error' );
	hud.textContent = `failed to load ${ modelUrl }:\n${ err && err.message ? err.message : err }`;
	console.error( 'viewer: failed to load', modelUrl, err );
	throw err;

} );

// ---------------------------------------------------------------- probing
let probeTarget = null;

function getProbeTarget() {

	const size = renderer.getDrawingBufferSize( new THREE.Vector2() );
	if ( ! probeTarget ) {

		// Float if the context can render to it (EXT_color_buffer_float), else half float.
		const type = renderer.extensions.has( 'EXT_color_buffer_float' ) ? THREE.FloatType : THREE.HalfFloatType;
		probeTarget = new THREE.WebGLRenderTarget( size.x, size.y, { type, depthBuffer: true, samples: 0 } );

	}
	if ( probeTarget.width !== size.x || probeTarget.height !== size.y ) probeTarget.setSize( size.x, size.y );
	return probeTarget;

}

function probe( x, y, z, { source = 'target' } = {} ) {

	camera.updateMatrixWorld();
	const ndc = new THREE.Vector3( x, y, z ).project( camera );
	const size = renderer.getDrawingBufferSize( new THREE.Vector2() );
	const px = Math.floor( ( ndc.x + 1 ) / 2 * size.x );
	const py = Math.floor( ( ndc.y + 1 ) / 2 * size.y ); // GL convention: from the bottom
	const result = { pixel: [ px, size.y - 1 - py ], size: size.toArray(), ndc: ndc.toArray(), source, rgb: null, hit: null };
	if ( px < 0 || py < 0 || px >= size.x || py >= size.y || ndc.z < - 1 || ndc.z > 1 ) return result;

	// what is seen through the centre of that pixel
	const ray = new THREE.Raycaster();
	ray.setFromCamera( new THREE.Vector2( ( px + 0.5 ) / size.x * 2 - 1, ( py + 0.5 ) / size.y * 2 - 1 ), camera );
	const hits = ray.intersectObject( scene, true ).filter( ( h ) => h.object.visible );
	if ( hits.length ) {

		const h = hits[ 0 ];
		const nodes = [];
		for ( let o = h.object; o; o = o.parent ) if ( o.userData.gltfNode !== undefined ) nodes.push( o.userData.gltfNode );
		result.hit = { object: h.object.name, nodes, material: h.object.material?.name ?? null, point: h.point.toArray(), distance: h.distance };

	}

	if ( source === 'canvas' ) {

		render();
		const gl = renderer.getContext();
		const buf = new Uint8Array( 4 );
		gl.readPixels( px, py, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, buf );
		result.rgb = [ buf[ 0 ] / 255, buf[ 1 ] / 255, buf[ 2 ] / 255 ];

	} else {

		const rt = getProbeTarget();
		renderer.setRenderTarget( rt ); // render targets get linear output, no tone mapping
		renderer.render( scene, camera );
		renderer.setRenderTarget( null );
		let rgba;
		if ( rt.texture.type === THREE.FloatType ) {

			rgba = new Float32Array( 4 );
			renderer.readRenderTargetPixels( rt, px, py, 1, 1, rgba );

		} else {

			const half = new Uint16Array( 4 );
			renderer.readRenderTargetPixels( rt, px, py, 1, 1, half );
			rgba = Array.from( half, THREE.DataUtils.fromHalfFloat );

		}
		result.rgb = [ rgba[ 0 ], rgba[ 1 ], rgba[ 2 ] ];
		result.targetType = rt.texture.type === THREE.FloatType ? 'float' : 'half';

	}
	return result;

}

window.viewer = { ready, info, probe, setCamera, render, three: { THREE, renderer, scene, camera, controls } };
