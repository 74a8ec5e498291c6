<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
	<ExternalLoads name="externalloads">
		<objects>
			<ExternalForce name="right">
				<applied_to_body>foot_r</applied_to_body>
				<force_expressed_in_body>ground</force_expressed_in_body>
				<point_expressed_in_body>ground</point_expressed_in_body>
				<force_identifier>ground_force_r_v</force_identifier>
				<point_identifier>ground_force_r_p</point_identifier>
				<torque_identifier>ground_torque_r_</torque_identifier>
				<data_source_name>Unassigned</data_source_name>
			</ExternalForce>
			<ExternalForce name="left">
				<applied_to_body>foot_l</applied_to_body>
				<force_expressed_in_body>ground</force_expressed_in_body>
				<point_expressed_in_body>ground</point_expressed_in_body>
				<force_identifier>ground_force_l_v</force_identifier>
				<point_identifier>ground_force_l_p</point_identifier>
				<torque_identifier>ground_torque_l_</torque_identifier>
				<data_source_name>Unassigned</data_source_name>
			</ExternalForce>
		</objects>
		<groups />
		<datafile>grf.mot</datafile>
	</ExternalLoads>
</OpenSimDocument>
