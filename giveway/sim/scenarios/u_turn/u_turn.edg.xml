<edges>
    <edge id="EB_in" from="W1" to="CE" priority="2" numLanes="2" speed="13.89"/>
    <edge id="EB_out" from="CE" to="E1" priority="2" numLanes="1" speed="13.89"/>
    <edge id="WB_in" from="E2" to="CW" priority="2" numLanes="1" speed="13.89"/>
    <edge id="WB_out" from="CW" to="W2" priority="2" numLanes="1" speed="13.89"/>
    <edge id="median" from="CE" to="CW" priority="1" numLanes="1" speed="8.33"/>
</edges>
